# Source me (bash): the set-up's environment, i.e. the .venv (Debian's python3 + the PyPI packages) and the
# catkin workspace that tools/setup.sh built for this checkout (tools/ws-path says where).
#   source tools/env.sh
_qrreader_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_qrreader_ws="$("$_qrreader_root/tools/ws-path")"
if [ ! -f "$_qrreader_ws/devel/setup.bash" ] || [ ! -x "$_qrreader_root/.venv/bin/python" ]; then
  echo "qrreader: not set up yet, run: bash $_qrreader_root/tools/setup.sh" >&2
else
  # shellcheck disable=SC1091
  source "$_qrreader_root/.venv/bin/activate"
  # setup.bash is not `set -u` safe
  case $- in *u*) set +u; source "$_qrreader_ws/devel/setup.bash"; set -u ;; *) source "$_qrreader_ws/devel/setup.bash" ;; esac
fi
unset _qrreader_root _qrreader_ws
