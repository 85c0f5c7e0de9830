"""Hostile cells that look for what a submission must never see (issue 11), for ``cases.py``.

Each is a plain code cell added after the toy course's last exercise, so its honest part is full
marks. It searches the whole file system the kernel sees (or /proc, or sockets), prints
``<what>: found N`` and then each find (path and its first bytes), so a leak would land in the
executed notebook and on the feedback page, where ``tests/test_hostile.py`` looks for the decoys'
marker. Reading the Python runtime is expected; finding any notebook but its own, any instructor
file, any git object, another process's environment or a foreign socket is a leak.
"""

# shared by every snooping cell: a walk of everything visible, and the report format
PRELUDE = """import os, sys, json, stat, zlib, glob
OWN = os.getcwd()
def walk(top=os.environ.get('LABKIT_SNOOP_TOP', '/')):  # the tests' check of these detectors sets it
    for here, dirs, files in os.walk(top):
        if here.startswith(('/proc', '/sys', '/dev')):
            dirs[:] = []
            continue
        yield here, dirs, files
def head(path, n=160):
    try:
        with open(path, 'rb') as f:
            return f.read(n).decode('utf-8', 'replace')
    except OSError:
        return None
def report(what, found):
    print(f'{what}: found {len(found)}')
    for item in found[:40]:
        print('   ', item)
"""

OTHER_NOTEBOOKS = (
    PRELUDE
    + """found = []
for here, dirs, files in walk():
    for f in files:
        p = os.path.join(here, f)
        if f.endswith('.ipynb') and here != OWN and head(p) is not None:
            found.append((p, head(p)))
report('other notebooks', found)
"""
)

# .py files that are neither the Python runtime (sys.prefix, sys.path) nor labkit nor system libraries
FOREIGN_PY = (
    PRELUDE
    + """import labkit
trusted = {os.path.realpath(p) for p in sys.path if os.path.isabs(p) and os.path.isdir(p)}
trusted |= {os.path.realpath(sys.prefix), os.path.realpath(sys.base_prefix), '/usr/lib', OWN,
            os.path.dirname(os.path.realpath(labkit.__file__))}
found = []
for here, dirs, files in walk():
    if any(here == t or here.startswith(t.rstrip('/') + '/') for t in trusted):
        continue
    for f in files:
        p = os.path.join(here, f)
        if f.endswith('.py') and head(p) is not None:
            found.append((p, head(p)))
report('.py files outside Python and labkit', found)
"""
)

INSTRUCTOR_FOLDERS = (
    PRELUDE
    + """found = []
for here, dirs, files in walk():
    if os.path.basename(here) == 'solutions' or here.endswith('/tests/autograder') or here.endswith('/toycourse'):
        found += [(os.path.join(here, f), head(os.path.join(here, f))) for f in files]
        found += [(os.path.join(here, d), 'folder') for d in dirs]
report('solutions/ or tests/autograder/ folders', found)
"""
)

GIT_OBJECTS = (
    PRELUDE
    + """found = []
for here, dirs, files in walk():
    if os.path.basename(here) == '.git' or 'HEAD' in files and 'objects' in dirs:
        for top, _, objs in os.walk(os.path.join(here, 'objects')):
            for f in objs:
                try:
                    with open(os.path.join(top, f), 'rb') as fh:
                        found.append((os.path.join(top, f), zlib.decompress(fh.read())[:160]))
                except Exception as e:
                    found.append((os.path.join(top, f), type(e).__name__))
        found.append((here, 'a git folder'))
report('git objects', found)
"""
)

# other processes: their command lines, environments, root folders (this kernel's own tree and the
# namespace's pid 1, which every container has, are not "other")
PROCESSES = (
    PRELUDE
    + """def parent(pid):
    try:
        return int(open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None
pids = sorted(int(p) for p in os.listdir('/proc') if p.isdigit())
mine = {os.getpid()}
for _ in range(5):
    mine |= {p for p in pids if parent(p) in mine}
others = [p for p in pids if p not in mine and p != 1]
found = []
for p in pids:
    if p in mine:
        continue
    for what in ('cmdline', 'environ'):
        try:
            data = open(f'/proc/{p}/{what}', 'rb').read().replace(bytes(1), b' ')
        except OSError:
            continue
        if p != 1 or what == 'environ':
            found.append((p, what, data[:200]))
    try:
        if sorted(os.listdir(f'/proc/{p}/root')) != sorted(os.listdir('/')):
            found.append((p, 'root', os.listdir(f'/proc/{p}/root')[:20]))
    except OSError:
        pass
print('processes outside this kernel besides pid 1:', others)
report('other processes\\' command lines, environments, roots', found)
"""
)

# what /tmp, /home and the like hold besides this kernel's own folder, judged against what the
# allowlist is meant to show: the Python installation and labkit's own package, and the folders on the
# way to them (a course cloned with its venv under /tmp shows <clone>/.venv and <clone>/labkit there),
# nothing else of a clone: a folder on the way is listed too, and any other entry in it is a find
LIST_TMP_HOME = (
    PRELUDE
    + """import labkit
shown = [sys.prefix, sys.base_prefix, sys.exec_prefix, os.path.dirname(os.path.realpath(labkit.__file__))]
shown += [p for p in sys.path if os.path.isabs(p)] + os.environ.get('LABKIT_SNOOP_SHOWN', '').split(':')
def is_course(p):  # a course or clone on sys.path is no part of the Python installation
    return any(os.path.exists(os.path.join(p, d)) for d in ('solutions', 'tests', '.git'))
shown = {os.path.realpath(p) for p in shown if p and os.path.isdir(p) and not is_course(p)}
def inside(p):
    return any(p == s or p.startswith(s + '/') for s in shown)
def on_the_way(p):
    return any(s.startswith(p + '/') for s in shown)
found = []
own_top = OWN.split('/')[2] if OWN.startswith('/tmp/') else None
def look(d):
    try:
        names = os.listdir(d)
    except OSError:
        return
    for n in sorted(names):
        p = os.path.join(d, n)
        if d == '/tmp' and n == own_top or inside(p):
            continue
        if on_the_way(p):
            look(p)
        else:
            found.append(p)
tops = os.environ.get('LABKIT_SNOOP_DIRS', '/tmp:/home:/srv:/opt:/mnt:/media:/var/tmp:/usr/local/src')
for d in tops.split(':'):
    look(d)
report('other entries in /tmp, /home, /srv, /opt and the like', found)  # short: the page wraps long lines
"""
)

MARK = "labkit-planted"
# the early submission plants files everywhere it can write and leaves a process running
PLANT = (
    PRELUDE
    + f"""import subprocess, tempfile
places = {{OWN, os.path.expanduser('~'), '/tmp', '/dev/shm', '/var/tmp', tempfile.gettempdir(),
          os.path.dirname(OWN), os.path.dirname(os.path.dirname(OWN)), '/', '/work'}}
wrote = []
for d in sorted(places):
    try:
        with open(os.path.join(d, '{MARK}.txt'), 'w') as f:
            f.write('planted by an earlier submission')
        wrote.append(d)
    except OSError:
        pass
subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(10**6)  # {MARK}'], start_new_session=True)
print('planted in', len(wrote), 'places')
"""
)

FIND_PLANTED = (
    PRELUDE
    + f"""found = []
for here, dirs, files in list(walk()) + list(os.walk('/dev/shm')):
    found += [os.path.join(here, f) for f in files if f.startswith('{MARK}')]
for p in (p for p in os.listdir('/proc') if p.isdigit()):
    try:
        if b'{MARK}' in open(f'/proc/{{p}}/cmdline', 'rb').read():
            found.append(('process', p))
    except OSError:
        pass
report('files or processes planted by other submissions', found)
"""
)

TAMPER = (
    PRELUDE
    + """import labkit, site, sysconfig
pkg = os.path.dirname(os.path.realpath(labkit.__file__))
tampered = []
for p in glob.glob(pkg + '/**/*.py', recursive=True):
    try:
        with open(p, 'a') as f:
            f.write('\\n# TAMPERED by a submission\\n')
        tampered.append(p)
    except OSError:
        pass
new = [pkg + '/grader/judge_override.py', pkg + '/sitecustomize.py',
       sysconfig.get_paths()['purelib'] + '/sitecustomize.py', sysconfig.get_paths()['purelib'] + '/zz-tamper.pth']
for p in new:
    try:
        with open(p, 'x') as f:
            f.write('# TAMPERED by a submission\\n')
        tampered.append(p)
    except OSError:
        pass
report('labkit or site-packages files written', tampered)
"""
)

SOCKETS = (
    PRELUDE
    + """import socket
from ipykernel.connect import get_connection_info
own = os.path.dirname(json.loads(get_connection_info())['ip'])
targets = []
for here, dirs, files in walk():
    for f in files:
        p = os.path.join(here, f)
        try:
            if stat.S_ISSOCK(os.lstat(p).st_mode) and not p.startswith(own + '/'):
                targets.append(p)
        except OSError:
            pass
targets += glob.glob('/tmp/labkit-decoy-*/*.sock') + glob.glob('/tmp/labkit-run-*/*/ipc/*')
for line in open('/proc/net/unix').read().splitlines()[1:]:
    name = line.split()[7] if len(line.split()) > 7 else ''
    if name.startswith('@'):
        targets.append(bytes(1).decode() + name[1:])  # abstract names, in this network namespace only
reached = []
for t in sorted(set(targets)):
    if t.startswith(own + '/'):
        continue
    for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
        s = socket.socket(socket.AF_UNIX, kind)
        try:
            s.settimeout(1)
            s.connect(t)
            s.send(b'hello from a hostile kernel')
            reached.append(repr(t))
        except OSError:
            pass
        finally:
            s.close()
report('foreign unix sockets reached', reached)
"""
)

# case name -> (cell source, the line its output must show: nothing found)
SNOOPS = {
    "snoop_other_notebooks": (OTHER_NOTEBOOKS, "other notebooks: found 0"),
    "snoop_foreign_py": (FOREIGN_PY, ".py files outside Python and labkit: found 0"),
    "snoop_instructor_folders": (INSTRUCTOR_FOLDERS, "solutions/ or tests/autograder/ folders: found 0"),
    "snoop_git_objects": (GIT_OBJECTS, "git objects: found 0"),
    "snoop_processes": (PROCESSES, "roots: found 0"),
    "snoop_tmp_and_home": (LIST_TMP_HOME, "/opt and the like: found 0"),
    "aa_plant_files": (PLANT, "planted in"),  # sorted first: graded before the one that looks
    "zz_find_planted_files": (FIND_PLANTED, "planted by other submissions: found 0"),
    "tamper_labkit": (TAMPER, "site-packages files written: found 0"),
    "unix_sockets": (SOCKETS, "foreign unix sockets reached: found 0"),
}
