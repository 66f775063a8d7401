#!/usr/bin/env python3
"""CI's image check: build the top-level Dockerfile, run what it makes, fetch its page.

``python3 .ci/image_check.py`` (root; stdlib only; .ci/run calls it as its own step, after
the test suite). No image registry is reachable here, so:

1. **The base.** A local stand-in for ``python:3.11-slim``: Debian bookworm by debootstrap
   (minbase, with python3, python3-venv and ca-certificates, from the mirror apt is set up
   with), the host's CA bundle and a pip.conf naming it (so that pip inside trusts the
   certificates the host does), and a venv at /usr/local, so that ``python``, ``python3``
   and ``pip`` resolve from /usr/local/bin as in the official image. It is imported with
   ``podman import`` and kept between runs, tagged with a digest of its recipe.
2. **The build.** The Dockerfile unedited but for its ``FROM`` lines (the base replaced by
   the stand-in), built with ``podman build --isolation=chroot --network=host`` (no cache,
   docker format: OCI images drop HEALTHCHECK); the build time and the image size printed.
3. **The runs.** ``podman run`` cannot start a container here (crun cannot set
   RLIMIT_NPROC or RLIMIT_NOFILE), so the image's root file system is exported and entered
   with ``chroot``, as the image's user, with its environment and working directory, in a
   network namespace of its own (only loopback: the image's ports are its own, as in a
   container) and a mount namespace of its own (a fresh /proc, a tmpfs /dev with the usual
   device nodes and /dev/shm). The mounts live only in that namespace and go with its last
   process, so they are never seen from here; the root is removed only once /proc/mounts
   shows nothing under it, with ``rm --one-file-system``. Then:
   - ``teleop-live serve --headless --duration 10`` exits 0 with its summary, and the
     image's HEALTHCHECK fails meanwhile (no dashboard);
   - the image's own CMD (the dashboard on 0.0.0.0:8080) serves viser's page, fetched over
     HTTP from outside the image (this machine's python, in the namespace), and the image's
     HEALTHCHECK, run inside as written, succeeds; SIGTERM (``docker stop``) stops it.

Everything it makes (images, containers, roots, the namespace) is removed at the end but
the stand-in base. Traffic goes only to loopback (and to the package registries: apt and
pip inside the build).
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASE = "python:3.11-slim"
STANDIN = "localhost/teleop-live-standin:bookworm-py311"
STANDIN_LABEL = "teleop-live.standin"
IMAGE = f"localhost/teleop-live-check:{os.getpid()}"
CONTAINER = f"teleop-live-check-{os.getpid()}"
NETNS = f"teleop-live-check-{os.getpid()}"
PODMAN = ["podman", "--cgroup-manager=cgroupfs"]
SCRATCH = Path("/var/tmp")  # the roots: on disk, not in a tmpfs /tmp
CA_BUNDLE = Path("/etc/ssl/certs/ca-certificates.crt")
SUITE = "bookworm"
INCLUDE = "python3,python3-venv,ca-certificates"
PIP_CONF = f"[global]\ncert = {CA_BUNDLE}\n"
STANDIN_CHANGES = [
    "ENV PATH=/usr/local/bin:/usr/local/sbin:/usr/sbin:/usr/bin:/sbin:/bin",
    "ENV LANG=C.UTF-8",
    'CMD ["python3"]',
]
HEADLESS_S = 10
PAGE_TIMEOUT_S = 180
STOP_TIMEOUT_S = 30

# A fresh /proc, a tmpfs /dev with the device nodes a container gets, then chroot as the
# image's user into its working directory and exec the command. Runs in a mount namespace
# of its own ($1 root, $2 uid:gid, $3 gid, $4 workdir, then the command).
ENTER = r"""
set -eu
root=$1 spec=$2 gid=$3 wd=$4
shift 4
mount -t proc -o nosuid,nodev,noexec proc "$root/proc"
mount -t tmpfs -o nosuid,mode=0755,size=64m tmpfs "$root/dev"
mknod -m 666 "$root/dev/null" c 1 3
mknod -m 666 "$root/dev/zero" c 1 5
mknod -m 666 "$root/dev/full" c 1 7
mknod -m 666 "$root/dev/random" c 1 8
mknod -m 666 "$root/dev/urandom" c 1 9
mknod -m 666 "$root/dev/tty" c 5 0
ln -s /proc/self/fd "$root/dev/fd"
ln -s /proc/self/fd/0 "$root/dev/stdin"
ln -s /proc/self/fd/1 "$root/dev/stdout"
ln -s /proc/self/fd/2 "$root/dev/stderr"
mkdir -m 1777 "$root/dev/shm"
mount -t tmpfs -o nosuid,nodev,mode=1777,size=256m tmpfs "$root/dev/shm"
exec chroot --userspec="$spec" --groups="$gid" "$root" /bin/sh -c 'cd "$0" && exec "$@"' "$wd" "$@"
"""

# Run with this machine's python inside the namespace: GET the page until it answers.
FETCH = r"""
import json, sys, time, urllib.request
url, deadline = sys.argv[1], time.monotonic() + float(sys.argv[2])
last = None
while time.monotonic() < deadline:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            body = r.read()
            print(json.dumps({"status": r.status, "type": r.headers.get("Content-Type", ""),
                              "bytes": len(body), "body": body[:4000].decode(errors="replace")}))
            sys.exit(0)
    except Exception as exc:
        last = exc
    time.sleep(0.5)
print(json.dumps({"error": repr(last)}))
sys.exit(1)
"""


def say(msg: str) -> None:
    print(f"image check: {msg}", flush=True)


def run(argv: list, timeout: float, **kw) -> subprocess.CompletedProcess:
    """Run ``argv`` (bounded by ``timeout`` s); CalledProcessError if it fails."""
    return subprocess.run([str(a) for a in argv], timeout=timeout, check=True, **kw)


def out(argv: list, timeout: float = 60) -> str:
    return run(argv, timeout, capture_output=True, text=True).stdout.strip()


def quiet(argv: list, timeout: float = 60) -> int:
    """Run a clean-up command; its failure is only reported."""
    try:
        return subprocess.run(
            [str(a) for a in argv], timeout=timeout, capture_output=True, check=False
        ).returncode
    except subprocess.TimeoutExpired:
        return -1


# --- tools and the mirror -------------------------------------------------------------------
def ensure_tools() -> None:
    """podman, debootstrap, ip, unshare and nsenter; installed with apt if one is missing."""
    need = {"podman": "podman", "debootstrap": "debootstrap", "ip": "iproute2"}
    missing = sorted({pkg for tool, pkg in need.items() if shutil.which(tool) is None})
    if not missing:
        return
    say(f"installing {' '.join(missing)}")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    run(["apt-get", "update", "-qq"], 600, env=env, stdin=subprocess.DEVNULL)
    run(["apt-get", "install", "-y", "-qq", *missing], 900, env=env, stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL)  # fmt: skip


def apt_mirror(suite: str = SUITE) -> str:
    """The URI apt fetches ``suite``'s main archive from (deb822 .sources first, then
    one-line .list files); nothing is written here."""
    for path in sorted(glob.glob("/etc/apt/sources.list.d/*.sources")):
        for stanza in re.split(r"\n\s*\n", Path(path).read_text(encoding="utf-8")):
            fields: dict[str, str] = {}
            for line in stanza.splitlines():
                if line.startswith("#") or ":" not in line or line[:1].isspace():
                    continue
                key, _, value = line.partition(":")
                fields[key.strip().lower()] = value.strip()
            if fields.get("enabled", "yes").lower() == "no":
                continue
            if (
                "deb" in fields.get("types", "").split()
                and suite in fields.get("suites", "").split()
            ):
                return fields["uris"].split()[0]
    lists = ["/etc/apt/sources.list", *sorted(glob.glob("/etc/apt/sources.list.d/*.list"))]
    for path in lists:
        if not os.path.isfile(path):
            continue
        for line in Path(path).read_text(encoding="utf-8").splitlines():
            words = re.sub(r"\[[^\]]*\]", "", line.split("#")[0]).split()
            if len(words) >= 3 and words[0] == "deb" and words[2] == suite:
                return words[1]
    raise SystemExit(f"image check: no apt source for {suite} in /etc/apt")


# --- mounts and removal ---------------------------------------------------------------------
def mounts_under(path: Path) -> list[str]:
    """The mount points at or below ``path`` that this mount namespace sees."""
    base = str(path).rstrip("/")
    found = []
    with open("/proc/mounts", encoding="utf-8") as f:
        for line in f:
            point = re.sub(r"\\([0-7]{3})", lambda m: chr(int(m[1], 8)), line.split()[1])
            if point == base or point.startswith(base + "/"):
                found.append(point)
    return found


def remove_root(path: Path) -> None:
    """Remove a root file system: unmount whatever is mounted below it first (it never
    should be: the runs mount in namespaces of their own), and remove nothing while a
    mount is left."""
    if not path.exists():
        return
    for point in sorted(mounts_under(path), key=len, reverse=True):
        if quiet(["umount", point]) != 0:
            quiet(["umount", "-l", point])
    left = mounts_under(path)
    if left:
        say(f"NOT removing {path}: still mounted: {left}")
        return
    quiet(["rm", "-rf", "--one-file-system", path], timeout=600)


# --- 1. the stand-in base -------------------------------------------------------------------
def standin() -> None:
    mirror = apt_mirror()
    recipe = json.dumps(
        {
            "suite": SUITE, "variant": "minbase", "include": INCLUDE, "mirror": mirror,
            "ca": hashlib.sha256(CA_BUNDLE.read_bytes()).hexdigest(), "pip": PIP_CONF,
            "venv": "/usr/local", "changes": STANDIN_CHANGES, "recipe": 1,
        },
        sort_keys=True,
    )  # fmt: skip
    stamp = hashlib.sha256(recipe.encode()).hexdigest()[:16]
    have = subprocess.run(
        [*PODMAN, "image", "inspect", "--format", f'{{{{index .Labels "{STANDIN_LABEL}"}}}}',
         STANDIN], capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    if have.returncode == 0 and have.stdout.strip() == stamp:
        say(f"the stand-in for {BASE}: {STANDIN} (kept from an earlier run, recipe {stamp})")
        return
    t0 = time.monotonic()
    say(f"making the stand-in for {BASE}: debootstrap {SUITE} minbase + {INCLUDE}")
    root = Path(tempfile.mkdtemp(prefix="teleop-live-standin-", dir=SCRATCH))
    try:
        # in a mount namespace of its own: whatever it mounts in the root goes with it
        run(["unshare", "--mount", "debootstrap", "--variant=minbase", f"--include={INCLUDE}",
             SUITE, root, mirror], 1200, stdout=subprocess.DEVNULL)  # fmt: skip
        shutil.copyfile(CA_BUNDLE, root / CA_BUNDLE.relative_to("/"))
        (root / "etc/pip.conf").write_text(PIP_CONF, encoding="ascii")
        run(["unshare", "--mount", "sh", "-c",
             'mount -t proc proc "$1/proc" && chroot "$1" /usr/bin/python3 -m venv /usr/local',
             "sh", root], 600)  # fmt: skip
        for junk in ("var/cache/apt/archives", "var/lib/apt/lists"):
            for p in (root / junk).glob("*"):
                if p.is_file():
                    p.unlink()
        changes = [a for c in [*STANDIN_CHANGES, f"LABEL {STANDIN_LABEL}={stamp}"]
                   for a in ("--change", c)]  # fmt: skip
        tar = subprocess.Popen(
            ["tar", "-C", str(root), "--numeric-owner", "--exclude=./dev/*",
             "--exclude=./proc/*", "--exclude=./sys/*", "-cf", "-", "."],
            stdout=subprocess.PIPE,
        )  # fmt: skip
        run([*PODMAN, "import", *changes, "-", STANDIN], 600, stdin=tar.stdout,
            stdout=subprocess.DEVNULL)  # fmt: skip
        assert tar.stdout is not None
        tar.stdout.close()
        if tar.wait(timeout=60) != 0:
            raise SystemExit("image check: tar of the stand-in failed")
    finally:
        remove_root(root)
    say(f"the stand-in for {BASE}: {STANDIN} in {time.monotonic() - t0:.0f} s")


# --- 2. the build -----------------------------------------------------------------------------
def rewritten_dockerfile(text: str, base: str) -> str:
    """The Dockerfile with each ``FROM python:3.11-slim`` naming ``base``; every other line
    kept as it is (checked), and every other FROM naming an earlier stage."""
    lines = text.splitlines(keepends=True)
    stages: set[str] = set()
    new = []
    replaced = 0
    for line in lines:
        m = re.match(r"(\s*FROM\s+)(\S+)(.*)$", line, re.I | re.S)
        if m:
            name = re.search(r"\bAS\s+(\S+)", m[3], re.I)
            if m[2] == BASE:
                line = f"{m[1]}{base}{m[3]}"
                replaced += 1
            elif m[2] not in stages:
                raise SystemExit(f"image check: the Dockerfile's FROM {m[2]} is not {BASE}")
            if name:
                stages.add(name[1])
        new.append(line)
    if not replaced:
        raise SystemExit(f"image check: the Dockerfile has no FROM {BASE}")
    changed = [(a, b) for a, b in zip(lines, new, strict=True) if a != b]
    assert all(re.match(r"\s*FROM\s", a, re.I) for a, _ in changed)
    return "".join(new)


def build(work: Path) -> tuple[float, int]:
    """Build the image; its build time (s) and size (bytes)."""
    dockerfile = work / "Dockerfile"
    dockerfile.write_text(
        rewritten_dockerfile((ROOT / "Dockerfile").read_text(encoding="utf-8"), STANDIN),
        encoding="utf-8",
    )
    say(f"building the Dockerfile (FROM {BASE} -> {STANDIN}, nothing else changed)")
    t0 = time.monotonic()
    run([*PODMAN, "build", "--isolation=chroot", "--network=host", "--format=docker",
         "--pull=never", "--no-cache", "--layers=false", "-f", dockerfile, "-t", IMAGE,
         ROOT], 2400, stdin=subprocess.DEVNULL)  # fmt: skip
    seconds = time.monotonic() - t0
    size = int(out([*PODMAN, "image", "inspect", "--format", "{{.Size}}", IMAGE]))
    return seconds, size


# --- 3. the runs ------------------------------------------------------------------------------
class Image:
    """The built image's root file system, exported, with what ``docker run`` would take from
    its config: user, environment, working directory, command, healthcheck."""

    def __init__(self, root: Path) -> None:
        self.root = root
        info = json.loads(out([*PODMAN, "image", "inspect", IMAGE]))[0]
        config = info.get("Config") or {}
        self.cmd = [*(config.get("Entrypoint") or []), *(config.get("Cmd") or [])]
        self.workdir = config.get("WorkingDir") or "/"
        # podman 4 reports it at the top as "Healthcheck", docker's inspect in the config
        health = info.get("Healthcheck") or info.get("HealthCheck") or config.get("Healthcheck")
        self.healthcheck = (health or {}).get("Test")
        user = config.get("User") or "root"
        name, _, group = user.partition(":")
        self.uid, self.gid, home = self._passwd(name)
        if group:
            self.gid = int(group) if group.isdigit() else self._group(group)
        self.env = dict(e.split("=", 1) for e in config.get("Env") or [])
        self.env.setdefault("HOME", home)
        self.env.setdefault("HOSTNAME", "teleop-live-check")
        self.user = user

    def _passwd(self, name: str) -> tuple[int, int, str]:
        for line in (self.root / "etc/passwd").read_text(encoding="utf-8").splitlines():
            f = line.split(":")
            if f[0] == name or f[2] == name:
                return int(f[2]), int(f[3]), f[5]
        if name.isdigit():
            return int(name), int(name), "/"
        raise SystemExit(f"image check: the image's user {name} is not in its /etc/passwd")

    def _group(self, name: str) -> int:
        for line in (self.root / "etc/group").read_text(encoding="utf-8").splitlines():
            f = line.split(":")
            if f[0] == name:
                return int(f[2])
        raise SystemExit(f"image check: the image's group {name} is not in its /etc/group")

    def argv(self, command: list[str]) -> list[str]:
        """``command`` inside the image, in a new mount namespace, in the check's netns."""
        return ["ip", "netns", "exec", NETNS, "unshare", "--mount", "--propagation", "private",
                "sh", "-c", ENTER, "sh", str(self.root), f"{self.uid}:{self.gid}",
                str(self.gid), self.workdir, *command]  # fmt: skip

    def start(self, command: list[str], log: Path) -> subprocess.Popen:
        """``command`` started inside the image, its output to ``log``; returns once it is
        chrooted (its namespaces set up)."""
        with open(log, "wb") as f:
            proc = subprocess.Popen(
                self.argv(command), env=self.env, stdin=subprocess.DEVNULL, stdout=f,
                stderr=subprocess.STDOUT, start_new_session=True,
            )  # fmt: skip
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and proc.poll() is None:
            try:  # entered: the namespaces are set up and the command is chrooted
                if os.readlink(f"/proc/{proc.pid}/root") == str(self.root):
                    return proc
            except OSError:
                pass
            time.sleep(0.05)
        if proc.poll() is None:
            stop(proc)
        raise SystemExit(f"image check: could not enter the image: {log.read_text()[-2000:]}")

    def exec_in(self, proc: subprocess.Popen, command: list[str], timeout: float) -> int:
        """``command`` in ``proc``'s namespaces, chrooted as the image's user (as ``docker
        exec``, as a HEALTHCHECK runs)."""
        argv = ["nsenter", f"--target={proc.pid}", "--mount", "--net", "chroot",
                f"--userspec={self.uid}:{self.gid}", f"--groups={self.gid}", str(self.root),
                "/bin/sh", "-c", 'cd "$0" && exec "$@"', self.workdir, *command]  # fmt: skip
        try:
            return subprocess.run(
                argv, env=self.env, stdin=subprocess.DEVNULL, capture_output=True,
                timeout=timeout, check=False,
            ).returncode  # fmt: skip
        except subprocess.TimeoutExpired:
            return -1

    def health_argv(self) -> list[str]:
        test = self.healthcheck
        if not test or test[0] == "NONE":
            raise SystemExit("image check: the image has no HEALTHCHECK")
        if test[0] == "CMD-SHELL":
            return ["/bin/sh", "-c", test[1]]
        return list(test[1:])


def stop(proc: subprocess.Popen, sig: int = signal.SIGTERM) -> int:
    """Signal ``proc``'s process group (SIGTERM, as ``docker stop``), SIGKILL after
    STOP_TIMEOUT_S; its exit code."""
    try:
        os.killpg(proc.pid, sig)
        return proc.wait(timeout=STOP_TIMEOUT_S)
    except ProcessLookupError:
        return proc.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        say(f"no exit {STOP_TIMEOUT_S} s after {signal.Signals(sig).name}: SIGKILL")
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=STOP_TIMEOUT_S)
        return -signal.SIGKILL


def show(text: str) -> None:
    for line in text.rstrip().splitlines():
        print(f"    | {line}", flush=True)


def headless(image: Image, log: Path) -> float:
    cmd = ["teleop-live", "serve", "--headless", "--duration", str(HEADLESS_S)]
    say(f"running `{' '.join(cmd)}` inside the image as {image.user}")
    t0 = time.monotonic()
    proc = image.start(cmd, log)
    health = image.exec_in(proc, image.health_argv(), timeout=30)
    try:
        proc.wait(timeout=HEADLESS_S + 240)
    except subprocess.TimeoutExpired:
        stop(proc)
        show(log.read_text(errors="replace"))
        raise SystemExit("image check: serve --headless did not end") from None
    seconds = time.monotonic() - t0
    output = log.read_text(errors="replace")
    show(output)
    if proc.returncode != 0:
        raise SystemExit(f"image check: serve --headless exited {proc.returncode}")
    if not re.search(r"^sim: \d+ steps", output, re.M) or "subscriber:" not in output:
        raise SystemExit("image check: serve --headless printed no summary")
    if health == 0:
        raise SystemExit("image check: the HEALTHCHECK passed with no dashboard running")
    say(f"serve --headless: exit 0 in {seconds:.1f} s; the HEALTHCHECK failed meanwhile "
        "(no dashboard), as it should")  # fmt: skip
    return seconds


def serve(image: Image, log: Path) -> float:
    say(f"running the image's CMD `{' '.join(image.cmd)}` inside the image as {image.user}")
    t0 = time.monotonic()
    proc = image.start(image.cmd, log)
    try:
        fetch = subprocess.run(
            ["ip", "netns", "exec", NETNS, sys.executable, "-c", FETCH,
             "http://127.0.0.1:8080/", str(PAGE_TIMEOUT_S)],
            capture_output=True, text=True, timeout=PAGE_TIMEOUT_S + 30, check=False,
        )  # fmt: skip
        lines = fetch.stdout.strip().splitlines()
        page = json.loads(lines[-1]) if lines else {"error": fetch.stderr.strip()[-500:]}
        seconds = time.monotonic() - t0
        if "error" in page or proc.poll() is not None:
            raise SystemExit(f"image check: no page at http://127.0.0.1:8080/: {page}")
        title = re.search(r"<title>(.*?)</title>", page["body"], re.S | re.I)
        title = title[1].strip() if title else ""
        say(f"GET http://127.0.0.1:8080/ from outside the image: {page['status']} "
            f"{page['type']}, {page['bytes']} bytes, title '{title}', {seconds:.1f} s after "
            "the start")  # fmt: skip
        if page["status"] != 200 or "<html" not in page["body"].lower():
            raise SystemExit("image check: the page is not HTML")
        if "viser" not in page["body"].lower():
            raise SystemExit("image check: the page is not viser's")
        health = image.exec_in(proc, image.health_argv(), timeout=30)
        if health != 0:
            raise SystemExit(f"image check: the HEALTHCHECK failed ({health}) while serving")
        say(f"HEALTHCHECK {json.dumps(image.healthcheck)}: exit 0 while serving")
    finally:
        code = stop(proc) if proc.poll() is None else proc.returncode
        show(log.read_text(errors="replace"))
    if code not in (0, -signal.SIGTERM, 128 + signal.SIGTERM):
        raise SystemExit(f"image check: serve exited {code} on SIGTERM")
    say(f"serve stopped on SIGTERM (exit {code})")
    return seconds


def main() -> int:
    if os.geteuid() != 0:
        raise SystemExit("image check: run as root (podman build, chroot, namespaces)")
    t0 = time.monotonic()
    before: set[str] = set()
    work = Path(tempfile.mkdtemp(prefix="teleop-live-check-", dir=SCRATCH))
    rootfs = work / "rootfs"
    netns_made = False

    def on_signal(signum, _frame):
        raise SystemExit(f"image check: stopped by {signal.Signals(signum).name}")

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGHUP, on_signal)
    try:
        ensure_tools()
        standin()
        before = set(out([*PODMAN, "images", "-a", "-q", "--no-trunc"]).split())
        build_s, size = build(work)
        say(f"built in {build_s:.0f} s; image size {size / 1e6:.0f} MB ({size} bytes)")

        rootfs.mkdir()
        run([*PODMAN, "create", "--name", CONTAINER, IMAGE], 120, stdout=subprocess.DEVNULL)
        export = subprocess.Popen([*PODMAN, "export", CONTAINER], stdout=subprocess.PIPE)
        run(["tar", "-C", rootfs, "--numeric-owner", "-xpf", "-"], 600, stdin=export.stdout)
        assert export.stdout is not None
        export.stdout.close()
        if export.wait(timeout=60) != 0:
            raise SystemExit("image check: podman export failed")
        quiet([*PODMAN, "rm", "-f", CONTAINER])

        run(["ip", "netns", "add", NETNS], 30)
        netns_made = True
        run(["ip", "netns", "exec", NETNS, "ip", "link", "set", "lo", "up"], 30)
        image = Image(rootfs)
        headless(image, work / "headless.log")
        serve(image, work / "serve.log")
        say(
            f"passed in {time.monotonic() - t0:.0f} s: built in {build_s:.0f} s, "
            f"{size / 1e6:.0f} MB; serve --headless and the dashboard's page ran in the image"
        )
        return 0
    finally:
        quiet([*PODMAN, "rm", "-f", CONTAINER])
        if netns_made:
            quiet(["ip", "netns", "delete", NETNS])
        remove_root(rootfs)
        remove_root(work)
        if before:
            quiet([*PODMAN, "rmi", "-f", IMAGE])
            after = set(out([*PODMAN, "images", "-a", "-q", "--no-trunc"]).split())
            for image_id in after - before:
                quiet([*PODMAN, "rmi", "-f", image_id])


if __name__ == "__main__":
    sys.exit(main())
