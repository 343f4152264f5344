"""The header every benchmark prints: the command, the machine, the versions, the commit."""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
from pathlib import Path

import control as ct
import numpy as np
import scipy


def cpu_model() -> str:
    """The processor's name from ``/proc/cpuinfo``, or what `platform` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine(argv) -> str:
    """Three lines: the command that printed the table, the machine, the software and commit."""
    root = Path(__file__).parents[1]
    try:
        rev = subprocess.run(
            ["git", "-C", str(root), "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        rev = "unknown"
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "?"
    return "\n".join(
        [
            f"command: {shlex.join(['python', *argv])}",
            f"machine: {cpu_model()}, {os.cpu_count()} CPUs ({usable} usable), "
            f"{platform.platform()}",
            f"Python {platform.python_version()} ({platform.python_implementation()}), "
            f"numpy {np.__version__}, scipy {scipy.__version__}, control {ct.__version__}, "
            f"ftdsc_blocks at {rev}",
        ]
    )
