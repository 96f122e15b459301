"""`dishbot doctor [--json] [--render]`: what this installation and this machine are, for a bug
report or before reading a timing: versions, cores, load, memory, headless rendering (EGL),
the compiled-kernel caches (numba's, of the planner and of perception), chromium.

Fast and safe: nothing is compiled, no Drake world is built (unless `--render` asks for one
frame), nothing is written. Versions come from the installed packages' metadata (no imports);
the kernel caches are judged from numba's index files beside their source (`__pycache__`,
or NUMBA_CACHE_DIR), without loading them; EGL is asked through libEGL itself (ctypes:
eglQueryDevicesEXT, eglInitialize on the first device - what Drake's VTK renderer uses
without a display).
"""

from __future__ import annotations

import os
import platform
import re
import sys
import time
from pathlib import Path

HELP = ("report this installation and machine: versions, cores, load, memory, EGL rendering, "
        "the compiled-kernel caches, chromium (for bug reports and before timing anything)")

PACKAGES = ("dishbot", "numpy", "scipy", "numba", "llvmlite", "drake", "open3d", "opencv-python-headless",
            "textual", "textual-serve", "textual-image", "mcap", "foxglove-sdk", "pyyaml", "matplotlib",
            "dask", "distributed", "pytest", "pytest-xdist")
ROOT = Path(__file__).resolve().parents[2]
# The numba kernels and how their source declares a cached one (the decorator's line is the
# line number in numba's cache file name; `inline="always"` ones are inlined, not cached).
_NJIT_CACHED = re.compile(r"^\s*@njit\(cache=True(?!.*inline=\"always\")")
KERNELS = {
    "planner": (ROOT / "planning" / "kernel.py", _NJIT_CACHED),
    "planner-exact": (ROOT / "planning" / "kernel_exact.py", _NJIT_CACHED),
    "perception": (ROOT / "scene" / "perception" / "kernels.py", re.compile(r"^@_kernel\(")),
}


def add_arguments(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--render", action="store_true",
                        help="also build the isolated-cup Drake world and render one frame (a few seconds): "
                             "rendering proven, not only EGL found")


def versions() -> dict[str, str]:
    from sessions.recorder import package_versions

    out = package_versions(PACKAGES)
    out["python"] = f"{out['python']} ({sys.executable})"
    return out


def machine() -> dict:
    cores = os.cpu_count() or 0
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = cores
    meminfo = {}
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                key, _, rest = line.partition(":")
                meminfo[key] = float(rest.split()[0]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {"system": f"{platform.system()} {platform.release()} {platform.machine()}",
            "host": platform.node(), "cores": cores, "cores_usable": usable, "load_average": load,
            "memory_total_gb": round(meminfo["MemTotal"] / 1e9, 1) if "MemTotal" in meminfo else None,
            "memory_available_gb": round(meminfo["MemAvailable"] / 1e9, 1) if "MemAvailable" in meminfo else None}


def egl() -> dict:
    """libEGL asked for its devices and the first one initialised (headless EGL, as Drake's
    renderer uses it); `available` False with the reason otherwise."""
    import ctypes
    import ctypes.util

    if not ctypes.util.find_library("EGL"):
        return {"available": False, "reason": "libEGL not found (Debian: apt-get install libegl1)"}
    try:
        lib = ctypes.CDLL("libEGL.so.1")
        lib.eglGetProcAddress.restype = ctypes.c_void_p
        lib.eglGetProcAddress.argtypes = [ctypes.c_char_p]
        query = lib.eglGetProcAddress(b"eglQueryDevicesEXT")
        platform_display = lib.eglGetProcAddress(b"eglGetPlatformDisplayEXT")
        if not query or not platform_display:
            return {"available": False, "reason": "libEGL has no device extension (EGL_EXT_device_enumeration)"}
        query_devices = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p),
                                         ctypes.POINTER(ctypes.c_int))(query)
        count = ctypes.c_int(0)
        if not query_devices(0, None, ctypes.byref(count)) or count.value < 1:
            return {"available": False, "reason": "libEGL found no device"}
        devices = (ctypes.c_void_p * count.value)()
        query_devices(count.value, devices, ctypes.byref(count))
        get_display = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p,
                                       ctypes.c_void_p)(platform_display)
        display = get_display(0x313F, devices[0], None)      # EGL_PLATFORM_DEVICE_EXT
        lib.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]
        major, minor = ctypes.c_int(), ctypes.c_int()
        if not display or not lib.eglInitialize(display, ctypes.byref(major), ctypes.byref(minor)):
            return {"available": False, "reason": "eglInitialize failed on the first device"}
        lib.eglQueryString.restype = ctypes.c_char_p
        lib.eglQueryString.argtypes = [ctypes.c_void_p, ctypes.c_int]
        vendor = (lib.eglQueryString(display, 0x3053) or b"").decode(errors="replace")   # EGL_VENDOR
        lib.eglTerminate.argtypes = [ctypes.c_void_p]
        lib.eglTerminate(display)
        return {"available": True, "vendor": vendor, "version": f"{major.value}.{minor.value}",
                "devices": count.value}
    except (OSError, AttributeError, ValueError) as exc:
        return {"available": False, "reason": f"libEGL: {exc}"}


def kernel_cache(source: Path, declares: re.Pattern) -> dict:
    """Whether numba's on-disk cache holds every cached kernel of `source`: an index file
    (`<module>.<function>-<line>.pyXY.nbi`) for each, not older than the source (numba drops
    an index whose source changed). Judged from the files, nothing loaded."""
    lines = source.read_text(encoding="utf-8").splitlines()
    wanted = []
    for i, line in enumerate(lines):
        if declares.search(line):
            name = next((m.group(1) for m in (re.match(r"\s*def (\w+)", lines[j]) for j in range(i + 1, min(i + 4, len(lines)))) if m), None)
            if name:
                wanted.append(f"{source.stem}.{name}-{i + 1}.py{sys.version_info[0]}{sys.version_info[1]}.nbi")
    folder = Path(os.environ["NUMBA_CACHE_DIR"]) if os.environ.get("NUMBA_CACHE_DIR") else source.parent / "__pycache__"
    stamp = source.stat().st_mtime
    fresh = [w for w in wanted if (folder / w).is_file() and (folder / w).stat().st_mtime >= stamp]
    n, k = len(wanted), len(fresh)
    state = ("compiled" if n and k == n else "not compiled" if k == 0 else "partly compiled")
    return {"state": state, "kernels": n, "cached": k, "folder": str(folder)}


def chromium() -> dict:
    import shutil
    import subprocess

    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            try:
                out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=20).stdout
            except (OSError, subprocess.SubprocessError):
                out = ""
            version = next((l.strip() for l in out.splitlines() if "hromium" in l), out.strip()[:80])
            return {"path": path, "version": version}
    return {"path": None, "version": None, "note": "not installed (root: apt-get install -y chromium; "
                                                   "the browser tests install it themselves)"}


def render_check() -> dict:
    from scene.scenario import load_scenario
    from scene.world import DrakeWorld

    t0 = time.perf_counter()
    world = DrakeWorld(load_scenario("isolated-cup"), 0)
    built = time.perf_counter() - t0
    t0 = time.perf_counter()
    frame = world.render(noise=False)
    seconds = time.perf_counter() - t0
    import numpy as np

    return {"ok": bool(np.asarray(frame.rgb).std() > 1.0 and np.isfinite(frame.depth).any()),
            "image": list(frame.rgb.shape), "build_s": round(built, 2), "render_s": round(seconds, 3)}


def report(render: bool = False) -> dict:
    t0 = time.perf_counter()
    out = {"versions": versions(), "machine": machine(), "egl": egl(),
           "kernel_caches": {name: kernel_cache(*spec) for name, spec in KERNELS.items()},
           "chromium": chromium(), "checkout": str(ROOT)}
    if render:
        out["render"] = render_check()
    out["doctor_s"] = round(time.perf_counter() - t0, 3)
    return out


def format_report(r: dict) -> str:
    m, e = r["machine"], r["egl"]
    load = "unknown" if m["load_average"] is None else " ".join(f"{x:.2f}" for x in m["load_average"])
    busy = m["load_average"] is not None and m["load_average"][0] > 0.5 * max(m["cores_usable"], 1)
    lines = ["versions:"]
    width = max(len(k) for k in r["versions"])
    lines += [f"  {k:<{width}}  {v}" for k, v in r["versions"].items()]
    lines += [
        "machine:",
        f"  {m['system']} on {m['host']}, {m['cores']} cores ({m['cores_usable']} usable)",
        f"  load average {load} (1, 5, 15 min)" + ("  - busy: timings now are not the idle machine's" if busy else ""),
        f"  memory {m['memory_available_gb']} GB available of {m['memory_total_gb']} GB",
        "rendering:",
        (f"  EGL {e['version']} ({e['vendor']}), {e['devices']} device(s): headless rendering available"
         if e["available"] else f"  EGL not available: {e['reason']}"),
    ]
    if "render" in r:
        rr = r["render"]
        lines.append(f"  --render: {'a frame rendered' if rr['ok'] else 'the frame came out EMPTY'} "
                     f"({rr['image'][1]}x{rr['image'][0]}, world built in {rr['build_s']} s, rendered in {rr['render_s']} s)")
    lines.append("compiled kernels (numba's cache; the first use compiles what is missing, about a minute):")
    for name, c in r["kernel_caches"].items():
        lines.append(f"  {name:<10}  {c['state']} ({c['cached']} of {c['kernels']} kernels cached in {c['folder']})")
    c = r["chromium"]
    lines.append("browser:")
    lines.append(f"  chromium: {c['version']} ({c['path']})" if c["path"] else f"  chromium {c['note']}")
    lines.append(f"checkout: {r['checkout']}  (doctor took {r['doctor_s']} s)")
    return "\n".join(lines)


def run(args) -> int:
    from planning.safeio import dumps_json

    r = report(render=args.render)
    print(dumps_json(r, indent=2) if args.json else format_report(r))
    return 0
