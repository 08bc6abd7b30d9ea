# shellcheck shell=bash
# Namespace hosts reached by real SSH, for the tests of one-command multi-host runs (sourced
# after distributed_common.sh and namespace_hosts.sh, not run):
#   make_ssh_hosts PREFIX SUBNET COUNT
# makes the namespace hosts PREFIX-h1..hCOUNT (make_namespace_hosts) and starts Debian's sshd
# in the foreground inside each of h2..hCOUNT, on SUBNET.K:22 only, with its own config: a host
# key and a client key generated here, AuthorizedKeysFile in $work, no PAM, no passwords, root
# by key only (this config only), TMPDIR=$work/tmp-hK for the sessions (so that what a part
# leaves is visible). Writes $work/ssh/config (aliases h2..hCOUNT, known_hosts of the test, no
# agent) for consensus-launch --ssh-config. Everything is under $work; the sshd processes are
# in sshd_pids and are stopped by stop_ssh_hosts (the tests' extra_cleanup calls it).
# Returns 77 (skip) when sshd or ssh is missing.
# sshd_wrapper[hK], if set: words (split at blanks) that start hK's sshd, e.g. a time or mount
# namespace of its own (`unshare --time --monotonic=-1 --fork`); its sessions inherit it.
sshd_pids=()
declare -A sshd_wrapper=()
made_privsep_dir=

make_ssh_hosts() {
  local prefix=$1 subnet=$2 count=$3 k status=0
  [[ -x /usr/sbin/sshd ]] || return 77
  command -v ssh >/dev/null && command -v ssh-keygen >/dev/null || return 77
  make_namespace_hosts "$prefix" "$subnet" "$count" || return $?
  local dir=$work/ssh
  mkdir -m 700 "$dir"
  ssh-keygen -q -t ed25519 -N '' -C consensus-test-client -f "$dir/client_key"
  cp "$dir/client_key.pub" "$dir/authorized_keys"
  chmod 600 "$dir/authorized_keys"
  : >"$dir/known_hosts"
  : >"$dir/config"
  # sshd refuses to start without its privilege separation folder (made by the service).
  if [[ ! -d /run/sshd ]]; then
    mkdir -m 755 /run/sshd
    made_privsep_dir=1
  fi
  for ((k = 2; k <= count; k++)); do
    ssh-keygen -q -t ed25519 -N '' -C "h$k" -f "$dir/host_key_h$k"
    mkdir -m 700 "$work/tmp-h$k"
    cat >"$dir/sshd_config_h$k" <<EOF
ListenAddress $subnet.$k:22
HostKey $dir/host_key_h$k
PidFile none
AuthorizedKeysFile $dir/authorized_keys
PubkeyAuthentication yes
PasswordAuthentication no
KbdInteractiveAuthentication no
UsePAM no
PermitRootLogin prohibit-password
# The test's folder is under /tmp (world-writable): the per-component check would refuse it.
StrictModes no
SetEnv TMPDIR=$work/tmp-h$k
# Sessions whose client is gone (a link taken down) end within 30 s; the parts themselves end
# sooner, on their launcher's silence.
ClientAliveInterval 10
ClientAliveCountMax 3
LogLevel INFO
EOF
    # shellcheck disable=SC2086 # the wrapper's words
    ip netns exec "$prefix-h$k" ${sshd_wrapper[h$k]:-} /usr/sbin/sshd -D -f "$dir/sshd_config_h$k" \
      -E "$work/sshd-h$k.log" &
    sshd_pids+=($!)
    disown "$!" # stopped by stop_ssh_hosts (or the common cleanup), without a job notice
    echo "h$k,$subnet.$k $(cut -d' ' -f1,2 "$dir/host_key_h$k.pub")" >>"$dir/known_hosts"
    cat >>"$dir/config" <<EOF
Host h$k
  HostName $subnet.$k
  User root
  IdentityFile $dir/client_key
  IdentitiesOnly yes
  IdentityAgent none
  UserKnownHostsFile $dir/known_hosts
  GlobalKnownHostsFile /dev/null
  HostKeyAlias h$k
EOF
  done
  # Wait until every sshd answers (a login that runs `true`).
  for ((k = 2; k <= count; k++)); do
    local i
    for ((i = 0; i < 100; i++)); do
      ip netns exec "$prefix-h1" ssh -F "$dir/config" -o BatchMode=yes -o ConnectTimeout=2 \
        "h$k" true 2>/dev/null && break
      sleep 0.1
    done
    ((i < 100)) || {
      echo "sshd on h$k does not answer: $(tail -n 5 "$work/sshd-h$k.log")" >&2
      status=1
    }
  done
  return $status
}

# pids of the descendants of $1 (sshd's per-connection processes outlive a stopped listener).
descendants() {
  local child
  for child in $(pgrep -P "$1" || true); do
    echo "$child"
    descendants "$child"
  done
}

stop_ssh_hosts() {
  local pid child
  for pid in "${sshd_pids[@]}"; do
    for child in $(descendants "$pid"); do kill "$child" 2>/dev/null || true; done
    kill "$pid" 2>/dev/null || true
  done
  for pid in "${sshd_pids[@]}"; do wait "$pid" 2>/dev/null || true; done
  if [[ -n $made_privsep_dir ]]; then rmdir /run/sshd 2>/dev/null || true; fi
}

# teardown_ssh_hosts: the sshds, then the namespaces the test made (namespace_hosts.sh's
# `created`); a test sets extra_cleanup=teardown_ssh_hosts.
teardown_ssh_hosts() {
  local ns
  stop_ssh_hosts
  for ns in "${created[@]}"; do ip netns del "$ns" 2>/dev/null || true; done
}

# no_part_left: no process of the run and no part folder left on any host.
no_part_left() {
  local left
  left=$(pgrep -af -- "consensus-(agent|clock|launch)" | grep -F -- "$work" || true)
  left+=$(pgrep -af -- "consensus-launch --remote" || true)
  [[ -z $left ]] || fail "processes left running: $left"
  left=$(find "$work"/tmp-h* -mindepth 1 -maxdepth 1 2>/dev/null || true)
  [[ -z $left ]] || fail "part folders left on the hosts: $left"
}
