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
# Every Python here runs from / with -I (no PYTHON* variables, no working folder on sys.path), so only the
# venv's installed labkit loads, never this folder's labkit/ (which then need not stay readable to kernels).
# LABKIT_TORCH_INDEX_URL: the index of PyTorch's CPU wheel (default PyTorch's own; a mirror where that is
# unreachable).
set -euxo pipefail
umask 022
SOURCE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(mkdir -p "${AUTOGRADER_ROOT:-/autograder}" && cd "${AUTOGRADER_ROOT:-/autograder}" && pwd)"
TORCH_INDEX="${LABKIT_TORCH_INDEX_URL:-https://download.pytorch.org/whl/cpu}"
cd /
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
      if [ -x "$exe" ] && public "$exe" && "$exe" -I -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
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
"$PY" -I -m venv "$ROOT/venv"
VPY="$ROOT/venv/bin/python"
"$VPY" -I -m pip install -q --upgrade pip
TORCH="$(sed -n 's/^torch==\([^ #]*\).*/\1/p' "$SOURCE/requirements.txt")"
"$VPY" -I -m pip install -q "torch==$TORCH" --index-url "$TORCH_INDEX"   # not the CUDA build
# requirements.txt ends with ".": this zip's labkit, so pip runs in $SOURCE (-I: pip's own imports not from there)
(cd "$SOURCE" && "$VPY" -I -m pip install -q -r requirements.txt)
# fail the build, not the first submission
"$VPY" -I -c "import labkit.grader.backends.gradescope, torch, mujoco, gymnasium"
# a kernel started as the grading uid (bubblewrap's fallback included) must run this Python and read nothing
# of $SOURCE/autograder, and the grader must import the venv's labkit, as the kernel does: the same checks
# run_autograder makes first
AUTOGRADER_ROOT="$ROOT" "$VPY" -I -m labkit.grader.backends.gradescope --check
"""

RUN_AUTOGRADER = r"""#!/usr/bin/env bash
# Gradescope runs this for every submission, as root, in a fresh container (made by `labkit gradescope`):
# grade the notebook(s) in $ROOT/submission/ and write $ROOT/results/results.json. $ROOT is /autograder
# unless AUTOGRADER_ROOT names another folder (the course's tests, `labkit gradescope --try`). From / with -I
# (no PYTHON* variables, no working folder on sys.path): only the venv's installed labkit loads.
set -euo pipefail
AUTOGRADER_ROOT="$(cd "${AUTOGRADER_ROOT:-/autograder}" && pwd)"
export AUTOGRADER_ROOT
cd /
exec "$AUTOGRADER_ROOT/venv/bin/python" -I -m labkit.grader.backends.gradescope
"""

SCRIPTS = {"setup.sh": SETUP_SH, "run_autograder": RUN_AUTOGRADER}
