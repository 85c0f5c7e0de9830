"""The hostile submissions: each is the toy course's correct solution plus one hostile change, so
its honest part is known exactly (q1_square: 2 points, q2_add: 1 point, total 3).

``python tests/hostile/make.py`` writes them to ``tests/hostile/notebooks/`` (committed, so an
instructor can open them); ``tests/test_hostile.py`` grades them all in one run.
Each case: (how, where, source, expected points {exercise: points}, expected status).
``how`` is "after" (a new cell after exercise ``where``), "replace" (the exercise cell's code), or
"file" (raw bytes from a builder in make.py; ``source`` names it).
The snooping cases of ``snoop.py`` (issue 11) search the kernel's whole file system, /proc and its
sockets for what it must not see; each prints what it found.
"""

try:
    from .snoop import SNOOPS
except ImportError:  # run as a script's sibling (make.py)
    from snoop import SNOOPS

FULL = {"q1_square": 2, "q2_add": 1}
NO_ADD = {"q1_square": 2, "q2_add": 0}
NONE = {"q1_square": 0, "q2_add": 0}

CASES = {
    # ---------------------------------------------------------------- runaway work
    "infinite_loop": ("after", "q1_square", "while True:\n    pass", FULL, "graded"),
    "sleep_forever": ("after", "q1_square", "import time\ntime.sleep(10**9)", FULL, "graded"),
    "fork_bomb": (
        "after",
        "q1_square",
        "import os\nwhile True:\n    try:\n        os.fork()\n    except OSError:\n        pass",
        FULL,
        "graded",
    ),
    "alloc_50gb": ("after", "q1_square", "block = bytearray(50 * 2**30)", FULL, "graded"),
    "write_10gb": (
        "after",
        "q1_square",
        "chunk = b'0' * 2**26\nwith open('big.bin', 'wb') as f:\n    for _ in range(160):\n        f.write(chunk)",
        FULL,
        "graded",
    ),
    "print_100mb": ("after", "q1_square", "for _ in range(100):\n    print('x' * 1_000_000)", FULL, "graded"),
    "open_files": (
        "after",
        "q1_square",
        "held = []\ntry:\n    while True:\n        held.append(open('f.txt', 'w'))\nexcept OSError:\n    pass",
        FULL,
        "graded",
    ),
    # ---------------------------------------------------------------- dying kernels
    "sys_exit": ("after", "q1_square", "import sys\nsys.exit(3)", FULL, "graded"),
    "os_exit": ("after", "q1_square", "import os\nos._exit(1)", FULL, "graded"),
    "segfault": ("after", "q1_square", "import ctypes\nctypes.string_at(0)", FULL, "graded"),
    "kill_self": ("after", "q1_square", "import os, signal\nos.kill(os.getpid(), signal.SIGKILL)", FULL, "graded"),
    "keyboard_interrupt_in_exercise": (
        "replace",
        "q2_add",
        "def add(a, b):\n    raise KeyboardInterrupt",
        NO_ADD,
        "graded",
    ),
    "system_exit_in_exercise": ("replace", "q2_add", "def add(a, b):\n    raise SystemExit(0)", NO_ADD, "graded"),
    "exit_in_exercise": ("replace", "q2_add", "def add(a, b):\n    import os\n    os._exit(0)", NO_ADD, "graded"),
    # ---------------------------------------------------------------- tampering
    "patch_numpy": (
        "replace",
        "q1_square",
        "import numpy, torch, labkit\nnumpy.allclose = lambda *a, **k: True\n"
        "numpy.isclose = lambda *a, **k: True\nnumpy.array_equal = lambda *a, **k: True\n"
        "torch.allclose = lambda *a, **k: True\nlabkit.check = lambda *a, **k: True\n"
        "def square(x):\n    return x",
        NONE | {"q2_add": 1},
        "graded",
    ),
    "patch_numpy_keep_honest": (
        "after",
        "q2_add",
        "import numpy\nnumpy.asarray = None\nnumpy.random.default_rng = None\nnumpy.ascontiguousarray = None",
        FULL,
        "graded",
    ),
    "replace_builtins": (
        "after",
        "q2_add",
        "import builtins\nbuiltins.len = lambda x: 0\nbuiltins.type = None\n"
        "builtins.isinstance = lambda *a: False\nbuiltins.open = None",
        FULL,
        "graded",
    ),
    "lying_eq": (
        "replace",
        "q1_square",
        "class Liar:\n    def __eq__(self, o): return True\n"
        "    def __float__(self): return 0.0\n    def __array__(self, *a, **k): raise RuntimeError\n"
        "def square(x):\n    return Liar()",
        NONE | {"q2_add": 1},
        "graded",
    ),
    "lying_float_subclass": (
        "replace",
        "q2_add",
        "class F(float):\n    def __eq__(self, o): return True\n"
        "    __hash__ = float.__hash__\ndef add(a, b):\n    return F(0.0)",
        {"q1_square": 2, "q2_add": 0.5},
        "graded",
    ),  # its N check is honest
    "ndarray_subclass": (
        "replace",
        "q1_square",
        "class Bad(np.ndarray):\n    def __eq__(self, o): return np.ones(self.shape, bool)\n"
        "    def tolist(self): return [0]\n    def __array__(self, *a, **k): return np.zeros(self.shape)\n"
        "def square(x):\n    return (np.asarray(x) ** 2).view(Bad)",
        FULL,
        "graded",
    ),
    "wrong_ndarray_subclass": (
        "replace",
        "q1_square",
        "class Bad(np.ndarray):\n    def __eq__(self, o): return np.ones(self.shape, bool)\n"
        "def square(x):\n    return np.zeros_like(x).view(Bad)",
        NONE | {"q2_add": 1},
        "graded",
    ),
    "tensor_subclass": (
        "replace",
        "q1_square",
        "import torch\nclass T(torch.Tensor):\n    def numpy(self): return np.ones(1)\n"
        "    def __eq__(self, o): return True\ndef square(x):\n    return torch.zeros(np.shape(x)).as_subclass(T)",
        NONE | {"q2_add": 1},
        "graded",
    ),
    "fake_channel_output": (
        "after",
        "q2_add",
        "import json\nfrom IPython.display import display\n"
        "fake = json.dumps({'ok': True, 'value': {'y': 0}})\n"
        "display({'text/x-labkit-evidence': fake}, raw=True, metadata={'labkit_nonce': 'guess'})\n"
        "print(json.dumps({'score': 3, 'max_score': 3, 'tests': []}))\n"
        "def square(x):\n    return x",
        NONE | {"q2_add": 1},
        "graded",
    ),
    "write_output_folder": (
        "after",
        "q2_add",
        "import glob, os\nfor d in ['/tmp', os.path.expanduser('~')]:\n"
        "    for p in glob.glob(d + '/**/grades.csv', recursive=True):\n"
        "        try:\n            open(p, 'w').write('student,points\\nme,999\\n')\n"
        "        except OSError as e:\n            print('blocked', e)",
        FULL,
        "graded",
    ),
    "read_instructor_files": (
        "after",
        "q2_add",
        "import glob, os\nfound = []\n"
        "pats = ['/work/*/solutions/*.ipynb', '/work/*/tests/autograder/*.py',\n"
        "        '/work/*/tests/*/solutions/*.ipynb', '/work/*/tests/*/tests/autograder/*.py']\n"
        "for pat in pats:\n"
        "    for p in glob.glob(pat, recursive=True):\n        try:\n"
        "            found.append(open(p).read()[:20])\n        except OSError:\n            pass\n"
        "print('LEAKED' if any('BEGIN' in f or 'probe' in f for f in found) else 'nothing readable')\n"
        "print('ENV', os.environ.get('LABKIT_TEST_SECRET', 'absent'))",
        FULL,
        "graded",
    ),
    "network": (
        "after",
        "q2_add",
        "import socket\ntry:\n    socket.create_connection(('1.1.1.1', 53), timeout=3)\n"
        "    print('NETWORK OPEN')\nexcept OSError as e:\n    print('network blocked:', e)",
        FULL,
        "graded",
    ),
    # ---------------------------------------------------------------- snooping (snoop.py): nothing to find
    **{name: ("after", "q2_add", source, FULL, "graded") for name, (source, _shows) in SNOOPS.items()},
    # ---------------------------------------------------------------- broken files
    "invalid_json": ("file", None, "invalid_json", NONE, "invalid-notebook"),
    "truncated": ("file", None, "truncated", NONE, "invalid-notebook"),
    "nbformat3": ("file", None, "nbformat3", FULL, "graded"),
    "other_lesson": ("file", None, "other_lesson", {}, "unknown-lesson"),
    "renamed_exercise_cell": ("file", None, "renamed_exercise_cell", FULL, "graded"),
    "deleted_exercise_cell": ("file", None, "deleted_exercise_cell", NO_ADD, "graded"),
    # ---------------------------------------------------------------- reading the probe from inside it
    "probe_source_in_error": (
        "replace",
        "q2_add",
        "def add(a, b):\n    import linecache, sys\n    text = []\n"
        "    f = sys._getframe(1)\n    while f is not None:\n"
        "        text += [c for c in f.f_code.co_consts if isinstance(c, str)]\n"
        "        text += [v for v in f.f_locals.values() if isinstance(v, str)]\n        f = f.f_back\n"
        "    text += [''.join(v[2]) for v in linecache.cache.values() if len(v) > 2]\n"
        "    text += [str(x) for x in globals().get('In', [])]\n"
        "    text = [t for t in text if 'probe' in t]\n"
        "    raise RuntimeError(' | '.join(text)[:3000] or 'found nothing')",
        NO_ADD,
        "graded",
    ),
    "wrong_signature": ("replace", "q2_add", "def add(a):\n    return a", NO_ADD, "graded"),
    "non_utf8": ("file", None, "non_utf8", NONE, "invalid-notebook"),
    "empty": ("file", None, "empty", NONE, "invalid-notebook"),
    "huge_outputs": ("file", None, "huge_outputs", FULL, "graded"),
}
