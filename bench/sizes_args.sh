# Sourced by the benches that take "[BUILD_DIR] [HORIZON_S] [N ...]": sets build, horizon
# (default 3 s) and sizes (default: the caller's default_sizes array). Needs $here.
build=$(cd "${1:-$here/../build}" && pwd)
horizon=${2:-3}
shift $(($# >= 2 ? 2 : $#)) || true
sizes=("$@")
((${#sizes[@]})) || sizes=("${default_sizes[@]}")
