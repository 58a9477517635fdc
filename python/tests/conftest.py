"""What the tests share: the repository, the `robopt` command line beside
the package (its numbers are the reference), and a scratch folder."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def robopt_binary() -> pathlib.Path:
    """The command line the package is compared with: $ROBOPT_BIN, else the
    workspace's release build (`cargo build --release`, which scripts/test runs)."""
    path = pathlib.Path(os.environ.get("ROBOPT_BIN", ROOT / "target" / "release" / "robopt"))
    if not path.is_file():
        pytest.fail(f"no robopt binary at {path}: run `cargo build --release` (scripts/test does) or set ROBOPT_BIN")
    return path


@pytest.fixture(scope="session")
def cli():
    """cli(*args) runs `robopt args…` and returns its stdout; --json output parsed."""
    binary = robopt_binary()

    def run(*args: str, parse: bool = True):
        done = subprocess.run(
            [str(binary), *map(str, args)], capture_output=True, text=True, timeout=300, cwd=ROOT
        )
        if done.returncode != 0:
            raise AssertionError(f"robopt {' '.join(map(str, args))} exited {done.returncode}: {done.stderr}")
        return json.loads(done.stdout) if parse else done.stdout

    return run


@pytest.fixture
def examples() -> pathlib.Path:
    return ROOT / "examples"


def shm_entries() -> set:
    """robopt's shared-memory files: the iceoryx2 pool's, in /dev/shm (others'
    files, made by whatever else runs on the machine, are not counted)."""
    try:
        return {e for e in os.listdir("/dev/shm") if "iox2" in e or "robopt" in e}
    except FileNotFoundError:
        return set()


def child_pids() -> set:
    """This process's children, from /proc."""
    me, children = os.getpid(), set()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = pathlib.Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        # The parent pid is the 4th field, after the ")" that ends the name.
        fields = stat.rsplit(")", 1)[-1].split()
        if len(fields) > 1 and int(fields[1]) == me:
            children.add(int(entry))
    return children
