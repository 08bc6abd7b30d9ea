# shellcheck shell=bash
# hand_started_config FILE TAG [MAX_INDEX=16] [LEASE_MS=2000]: writes a loopback-only Cyclone
# config (interface lo, multicast off, unicast peer 127.0.0.1, automatic participant index up to
# MAX_INDEX, discovery tag TAG) for processes started by hand, without the launcher. Sourced by
# the distributed tests (distributed_common.sh) and by bench/repro_ddsc_crash.sh. The lease, like
# the launcher's, outlasts the clock's 1.5 s silence limit (docs/architecture.md, "Topics and QoS").
hand_started_config() {
  cat >"$1" <<EOF
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces><NetworkInterface name="lo" multicast="false"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>${3:-16}</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
      <Tag>$2</Tag>
      <LeaseDuration>${4:-2000}ms</LeaseDuration>
    </Discovery>
  </Domain>
</CycloneDDS>
EOF
}
