"""Security hygiene: native runs bind loopback (the Docker image opts in to every interface), and
nothing read from the network reaches a file path, a shell or eval."""
import ast
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from autopilot.__main__ import DEFAULT_GCS, DEFAULT_SIM
from autopilot.process import AutopilotProcess
from harness.hostile import CATEGORIES, Hostile
from uavlink.urls import Url, parse_url

ROOT = Path(__file__).resolve().parent.parent


def _proc_net(pid: int, kind: str) -> list[tuple[str, int, str]]:
    out = []
    with open(f"/proc/{pid}/net/{kind}") as f:
        next(f)
        for line in f:
            cols = line.split()
            hexaddr, hexport = cols[1].split(":")
            out.append((socket.inet_ntoa(bytes.fromhex(hexaddr)[::-1]), int(hexport, 16), cols[3]))
    return out


def test_default_urls_are_loopback():
    urls = [DEFAULT_SIM, *DEFAULT_GCS]
    import sitl.__main__ as sitl_main
    src = Path(sitl_main.__file__).read_text()
    urls.append(src.split('"--autopilot", default="', 1)[1].split('"', 1)[0])
    for u in urls:
        assert parse_url(u).host == "127.0.0.1", u


@pytest.mark.skipif(shutil.which("unshare") is None or shutil.which("ip") is None, reason="needs unshare and ip")
def test_uav_gcs_up_with_its_defaults_listens_on_loopback_only(tmp_path):
    """`uav-gcs up` with no options, in a network namespace of its own (so the default ports are
    free and every socket there is ours): every socket is bound to 127.0.0.1."""
    cmd = ["unshare", "-n", "sh", "-c", f"ip link set lo up && exec {sys.executable} -m gcs_tools up"]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        deadline = time.monotonic() + 15
        socks = []
        while time.monotonic() < deadline:
            time.sleep(0.5)
            if p.poll() is not None:
                err = p.stderr.read()
                if "Operation not permitted" in err:
                    pytest.skip("no permission for a network namespace")
                pytest.fail(f"uav-gcs up exited: {err}")
            socks = _proc_net(p.pid, "udp") + [s for s in _proc_net(p.pid, "tcp") if s[2] == "0A"]
            ports = {port for _, port, _ in socks}
            if {14560, 5760} <= ports and len(_proc_net(p.pid, "udp")) >= 3:
                break
        print(socks)
        assert {14560, 5760} <= {port for _, port, _ in socks}, socks
        assert all(addr == "127.0.0.1" for addr, _, _ in socks), socks
    finally:
        os.killpg(p.pid, signal.SIGTERM)
        p.wait(10)


def test_the_docker_image_opts_in_to_every_interface_explicitly():
    text = (ROOT / "Dockerfile").read_text()
    line = next(l for l in text.splitlines() if "UAV_GCS=" in l)
    assert "udpin:0.0.0.0:14550" in line and "tcpin:0.0.0.0:5760" in line


# --- nothing from the network reaches a file, a shell or eval --------------------------------

FORBIDDEN_MODULES = {"subprocess", "pickle", "marshal", "shelve", "shlex"}
# the only modules of the two programs that touch files: what they open comes from the command line
# (sitl/bench.py: JSBSim's log goes to a scratch directory and its banner to /dev/null; no network)
FILE_MODULES = {"uavmath/jit.py",  # hashes the kernel sources: the key of the compiled-code cache
                "autopilot/persistence.py", "autopilot/log_store.py", "autopilot/process.py", "autopilot/__main__.py",
                "sitl/airframe.py", "sitl/locations.py", "sitl/__main__.py", "sitl/bench.py",
                # terrain blocks in STATE_DIR/terrain: names made of a block's whole degrees, nothing a peer names
                "autopilot/terrain_disk.py"}
PATH_METHODS = {"read_text", "read_bytes", "write_text", "write_bytes", "unlink", "mkdir", "touch", "chmod",
                "rmdir", "symlink_to", "hardlink_to"}  # pathlib.Path's (names no other class here uses)
FILE_MODULE_NAMES = {"os", "tempfile", "shutil", "io", "pathlib"}
# exec only where a function is generated, as collections.namedtuple builds its methods: from a
# fixed template whose names are numbered slots or a MAVLink message's field names (pymavlink's
# classes, from the XML; checked to be identifiers), never from anything a peer or a file sends.
CODEGEN_MODULES = {"uavlink/wire.py",         # the HIL frames' encoders and decoders
                   "autopilot/dataflash.py"}  # the onboard log's per-type packers


def _sources():
    for pkg in ("autopilot", "sitl", "uavlink", "uavmath"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            yield path.relative_to(ROOT).as_posix(), ast.parse(path.read_text())


def test_no_shell_no_eval_no_unpickling_in_the_programs():
    for rel, tree in _sources():
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name.split(".")[0] for a in node.names] + [(getattr(node, "module", "") or "").split(".")[0]]
                assert not FORBIDDEN_MODULES & set(names), (rel, node.lineno)
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
                base = f.value.id if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) else ""
                builtin = isinstance(f, ast.Name) or base == "builtins"  # not re.compile
                if name == "exec" and builtin and rel in CODEGEN_MODULES:
                    continue
                if (builtin and name in ("eval", "exec", "compile", "__import__")) or \
                        (base == "os" and (name in ("system", "popen") or name.startswith(("exec", "spawn")))):
                    pytest.fail(f"{rel}:{node.lineno}: {name}")
                if name in ("loads", "load") and base in ("pickle", "marshal"):
                    pytest.fail(f"{rel}:{node.lineno}: {base}.{name}")


def test_only_the_file_modules_touch_files():
    for rel, tree in _sources():
        if rel in FILE_MODULES:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
                base = f.value.id if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) else ""
                touches = ((isinstance(f, ast.Name) and name == "open") or name in PATH_METHODS
                           or (base in FILE_MODULE_NAMES and name not in ("fspath", "times", "urandom", "getpid", "getppid", "_exit")))
                assert not touches, f"{rel}:{node.lineno}: {base + '.' if base else ''}{name}()"


class _Endpoint:
    def __init__(self, kind):
        self.url = Url(kind, "127.0.0.1", 1)

    def send(self, data, peer=None):
        pass


def test_hostile_traffic_opens_only_the_files_named_on_the_command_line(tmp_path):
    """An audit hook watches the autopilot process's handlers (parameters, plans and the signing
    key persisted as the running process does) under hostile traffic, including PARAM_SET and
    mission items whose names and fields look like paths: every file opened, renamed or removed
    is one of the three given on the command line (or its temporary sibling), and no shell,
    subprocess or eval is ever reached."""
    state = tmp_path / "state"
    state.mkdir()
    params, plans, key = state / "params.parm", state / "plans.json", state / "signing.key"
    proc = AutopilotProcess(Url("udpin", "127.0.0.1", 1), [], params, plans, key, False)
    proc.hil_endpoint = _Endpoint("udpin")
    gcs = _Endpoint("udpin")
    h = Hostile(random.Random(7))
    m = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    nasty = [b"../../etc/passwd", b"/tmp/x", b"WP_RADIUS;rm -rf", b"$(id)", b"`id`", b"__import__('os')"]
    frames = [mav.MAVLink_param_set_message(1, 1, n, 30.0, 9).pack(m) for n in nasty]
    frames += [mav.MAVLink_param_set_message(1, 1, b"WP_RADIUS", v, 9).pack(m) for v in (25.0, 26.0)]
    frames += [mav.MAVLink_statustext_message(6, n).pack(m) for n in nasty]
    frames += [h.sample(h.rng.choice(CATEGORIES)) or b"" for _ in range(4000)]
    frames += list(h.every_message(3, False))
    # warm-up: first use imports modules lazily (their .pyc files are opened then)
    for f in frames[:50] + list(h.every_message(1, False)):
        proc._on_gcs(gcs, f, ("127.0.0.1", 9999))
    allowed = {str(p) for p in (params, plans, key)}
    seen, bad = [], []

    def hook(event, args):
        if not watching:
            return
        if event in ("open", "os.rename", "os.remove", "os.unlink", "shutil.rmtree", "os.chmod"):
            for a in args[:2] if event == "os.rename" else args[:1]:
                if not isinstance(a, (str, bytes, os.PathLike)):
                    continue  # an fd
                path = Path(os.fsdecode(a))
                seen.append(str(path))
                ok = (str(path) in allowed or path == state
                      or (path.parent == state and path.name.startswith((".params.parm.", ".plans.json.",
                                                                          ".signing.key."))))
                if not ok:
                    bad.append((event, str(path)))
        elif event in ("subprocess.Popen", "os.system", "os.exec", "os.posix_spawn", "os.spawn", "exec", "compile",
                       "pickle.find_class", "marshal.loads"):
            bad.append((event, repr(args)[:80]))

    watching = False
    sys.addaudithook(hook)
    watching = True
    try:
        for i, f in enumerate(frames):
            proc._on_gcs(gcs, f, ("127.0.0.1", 10000 + i % 40))
    finally:
        watching = False
    assert not bad, bad[:5]
    assert str(params) in seen  # the WP_RADIUS sets were saved: the hook does see file writes
    assert proc.internal_errors == 0
