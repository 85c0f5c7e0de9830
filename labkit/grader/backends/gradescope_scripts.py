"""The two scripts at the root of a Gradescope autograder zip (:mod:`labkit.grader.backends.gradescope`).

Kept as text here, not as files beside this module, so an installed labkit (a wheel, which ships only
Python modules and data files) builds the same zip as a course clone.
"""

SETUP_SH = r"""#!/usr/bin/env bash
# Gradescope runs this once, as root, while it builds the autograder's image (made by `labkit gradescope`).
# It installs Python 3.11+ and the system libraries grading uses (bubblewrap: the kernel's sandbox, where the
# container allows it; EGL/GL: MuJoCo's headless rendering), then into $ROOT/venv the course's pinned
# packages (requirements.txt: PyTorch's CPU build first) and this zip's labkit. The kernels run as an
# unprivileged uid, so that Python must be one every user can run (not pyenv under /root): it is checked
# here, as that uid, so a Python it cannot run fails the build, not a student's submission.
set -euxo pipefail
umask 022
SOURCE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="${AUTOGRADER_ROOT:-/autograder}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends bubblewrap libegl1 libgl1 libgl1-mesa-dri ca-certificates

public() {  # every user may execute it and pass through every folder above it (pyenv under /root: no)
  local p
  p="$(readlink -f "$1")" || return 1
  while [ "$p" != / ]; do
    [ $(( 0$(stat -c %a "$p") & 1 )) -eq 1 ] || return 1
    p="$(dirname "$p")"
  done
}
pick() {  # the course is tested on 3.11; any 3.11+ has wheels for every pin
  for p in python3.11 python3.12 python3.13 python3; do
    for exe in "/usr/bin/$p" "/usr/local/bin/$p" "$(command -v "$p" || true)"; do
      if [ -x "$exe" ] && public "$exe" && "$exe" -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
        echo "$exe"; return 0
      fi
    done
  done
  return 1
}
PY="$(pick || true)"
if [ -z "$PY" ]; then   # Ubuntu 22.04's python3 is 3.10; its universe has 3.11
  apt-get install -y -qq --no-install-recommends python3.11
  PY=/usr/bin/python3.11
fi
apt-get install -y -qq --no-install-recommends "$(basename "$PY")-venv" || apt-get install -y -qq python3-venv || true
"$PY" -m venv "$ROOT/venv"
VPY="$ROOT/venv/bin/python"
"$VPY" -m pip install -q --upgrade pip
TORCH="$(sed -n 's/^torch==\([^ #]*\).*/\1/p' "$SOURCE/requirements.txt")"
"$VPY" -m pip install -q "torch==$TORCH" --index-url https://download.pytorch.org/whl/cpu   # not the CUDA build
cd "$SOURCE"   # requirements.txt ends with ".": this zip's labkit
"$VPY" -m pip install -q -r requirements.txt
"$VPY" -c "import labkit.grader.backends.gradescope, torch, mujoco, gymnasium"   # fail the build, not the first submission
# a kernel started as the grading uid (bubblewrap's fallback included) must run this Python and read nothing
# of $SOURCE/autograder: the same check run_autograder makes first
AUTOGRADER_ROOT="$ROOT" "$VPY" -m labkit.grader.backends.gradescope --check
"""

RUN_AUTOGRADER = r"""#!/usr/bin/env bash
# Gradescope runs this for every submission, as root, in a fresh container (made by `labkit gradescope`):
# grade the notebook(s) in $ROOT/submission/ and write $ROOT/results/results.json. $ROOT is /autograder
# unless AUTOGRADER_ROOT names another folder (the course's tests use that).
set -euo pipefail
export AUTOGRADER_ROOT="${AUTOGRADER_ROOT:-/autograder}"
exec "$AUTOGRADER_ROOT/venv/bin/python" -m labkit.grader.backends.gradescope
"""

SCRIPTS = {"setup.sh": SETUP_SH, "run_autograder": RUN_AUTOGRADER}
