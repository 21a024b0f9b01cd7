"""Measured runs of `solidtex run` and of peer tools, shared by perf_study.py and model_matrix.py.

The machine these scripts run on is shared, so wall time alone means little: every run records
CPU seconds (user + system, all threads) and peak resident memory from the kernel's rusage
(what `/usr/bin/time -f "%e %U %S %M"` prints), and the load average before and after.

Per-stage figures come from watching the process while it runs: `solidtex run -v` prints one
line to stderr when the input is loaded (`plan [...]`) and one when each stage finishes, so at
each such line the script reads the process's CPU time (`/proc/PID/stat`, all threads) and its
memory high-water mark (`/proc/PID/status` VmHWM). A stage's CPU is the difference between two
lines; its peak memory is the high-water mark at its end when that grew during the stage, and
otherwise the largest resident size sampled (every 20 ms) while it ran. What follows the last
stage line is the write of the output (and of the report).
"""

import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time

CLK_TCK = os.sysconf("SC_CLK_TCK")
STAGE_LINE = re.compile(r"^\[(\d+)/(\d+)\]\s+(\S+)\s+([0-9.]+) s")


def loadavg():
    with open("/proc/loadavg") as f:
        return [float(x) for x in f.read().split()[:3]]


def _proc_cpu(pid):
    """User + system CPU seconds of all threads of `pid` (None once it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / CLK_TCK
    except (OSError, IndexError, ValueError):
        return None


def _proc_mem(pid):
    """(VmRSS, VmHWM) in MB, or (None, None)."""
    rss = hwm = None
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    rss = int(line.split()[1]) / 1024
                elif line.startswith("VmHWM:"):
                    hwm = int(line.split()[1]) / 1024
    except OSError:
        pass
    return rss, hwm


def run_rusage(cmd, **popen_kw):
    """Runs `cmd` to completion; returns (returncode, stdout, stderr, wall, user, sys, maxrss_mb)."""
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         errors="replace", **popen_kw)
    out_chunks, err_chunks = [], []
    t_out = threading.Thread(target=lambda: out_chunks.append(p.stdout.read()))
    t_err = threading.Thread(target=lambda: err_chunks.append(p.stderr.read()))
    t_out.start()
    t_err.start()
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.monotonic() - t0
    t_out.join()
    t_err.join()
    p.returncode = os.waitstatus_to_exitcode(status)
    return dict(rc=p.returncode, stdout="".join(out_chunks), stderr="".join(err_chunks),
                wall_s=round(wall, 3), user_s=round(ru.ru_utime, 3), sys_s=round(ru.ru_stime, 3),
                cpu_s=round(ru.ru_utime + ru.ru_stime, 3), peak_mb=round(ru.ru_maxrss / 1024, 1))


def run_solidtex(binary, pipeline, inp, out, report, extra=()):
    """`solidtex run PIPELINE INP -o OUT --report REPORT -v`, measured per stage.

    Returns a dict: rc, wall_s, cpu_s, user_s, sys_s, peak_mb (whole process, rusage),
    load_before/after, phases (list of {name, wall_s, cpu_s, peak_mb, reported_s}: "load",
    one per stage, "write"), the parsed report (or None) and stderr.
    """
    cmd = [binary, "run", pipeline, inp, "-o", out, "--report", report, "-v", *extra]
    if os.path.exists(report):
        os.remove(report)
    load_before = loadavg()
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, errors="replace",
                         bufsize=1)
    window = {"max_rss": 0.0}
    done = threading.Event()

    def sampler():
        while not done.is_set():
            rss, _ = _proc_mem(p.pid)
            if rss is not None and rss > window["max_rss"]:
                window["max_rss"] = rss
            done.wait(0.02)

    th = threading.Thread(target=sampler, daemon=True)
    th.start()
    events = []  # (name, t, cpu, hwm, window_max_rss, reported_s)
    lines = []
    for line in p.stderr:
        lines.append(line)
        t = time.monotonic() - t0
        name = reported = None
        if line.startswith("plan [") and not any(e[0] == "load" for e in events):
            name = "load"
        else:
            m = STAGE_LINE.match(line)
            if m:
                name, reported = m.group(3), float(m.group(4))
        if name is None:
            continue
        cpu = _proc_cpu(p.pid)
        rss, hwm = _proc_mem(p.pid)
        wmax = window["max_rss"]
        # The next phase starts at this resident size: a floor for its peak when it is too
        # short for the sampler to see it.
        window["max_rss"] = rss or 0.0
        events.append((name, t, cpu, hwm, wmax, reported))
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.monotonic() - t0
    done.set()
    th.join()
    rc = os.waitstatus_to_exitcode(status)
    cpu_total = ru.ru_utime + ru.ru_stime
    peak_total = ru.ru_maxrss / 1024
    events.append(("write", wall, cpu_total, peak_total, window["max_rss"], None))

    phases = []
    prev_t, prev_cpu, prev_hwm = 0.0, 0.0, 0.0
    for name, t, cpu, hwm, wmax, reported in events:
        cpu = prev_cpu if cpu is None else cpu
        hwm = prev_hwm if hwm is None else hwm
        peak = hwm if hwm > prev_hwm + 0.5 else wmax
        phases.append(dict(name=name, wall_s=round(t - prev_t, 3), cpu_s=round(cpu - prev_cpu, 2),
                           peak_mb=round(peak, 1), reported_s=reported))
        prev_t, prev_cpu, prev_hwm = t, cpu, max(prev_hwm, hwm)
    rep = None
    if os.path.exists(report):
        with open(report) as f:
            rep = json.load(f)
    return dict(cmd=" ".join(cmd), rc=rc, wall_s=round(wall, 3), user_s=round(ru.ru_utime, 2),
                sys_s=round(ru.ru_stime, 2), cpu_s=round(cpu_total, 2), peak_mb=round(peak_total, 1),
                load_before=load_before, load_after=loadavg(), phases=phases, report=rep,
                stderr="".join(lines))


def snapshot_binary(repo, workdir, build=False, src=None):
    """Copies target/release/solidtex (or `src`, a copy made earlier) into `workdir` (others may
    rebuild it mid-run) and records the commit and which files were modified at that moment."""
    if build:
        for attempt in range(5):
            r = subprocess.run(["cargo", "build", "--release"], cwd=repo, capture_output=True, text=True)
            if r.returncode == 0:
                break
            print(f"cargo build failed (attempt {attempt + 1}), retrying in 60 s:\n"
                  f"{r.stderr[-2000:]}", file=sys.stderr)
            time.sleep(60)
        else:
            sys.exit("cargo build --release keeps failing")
    src = src or os.path.join(repo, "target", "release", "solidtex")
    dst = os.path.join(workdir, "solidtex")
    shutil.copy2(src, dst)
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=repo,
                          capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--short"], cwd=repo,
                           capture_output=True, text=True).stdout.split("\n")
    return dst, dict(commit=head, modified=[d.strip() for d in dirty if d.strip()],
                     binary_mtime=time.strftime("%Y-%m-%d %H:%M:%S UTC",
                                                time.gmtime(os.path.getmtime(src))))
