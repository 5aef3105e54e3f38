"""Training on several processes: `train_policy(..., nproc=N)` runs torchrun (standalone).

`run_torchrun` writes the call's arguments to JSON in the run folder, starts
`torchrun --standalone --nproc-per-node N -m dexforce_core.learn.launch ARGS` and
follows rank 0's stdout, where `main` prints one `DEXFORCE {json}` line per progress
report and one with the summary; anything else is passed on to the log. A rank that
fails ends the run with the tail of its error output.

On CPU the ranks talk gloo over loopback (GLOO_SOCKET_IFNAME=lo) with one torch thread
each unless told otherwise; on GPUs NCCL, one GPU per rank. A SIGTERM (the job's
cancel) sets every rank's stop flag; the flag is all-reduced, so all ranks stop at the
same step and rank 0 checkpoints before the grace period's SIGKILL.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from dexforce_core.errors import DexForceError

log = logging.getLogger(__name__)

PREFIX = "DEXFORCE "
ARGS_FILE = ".torchrun-args.json"


def torchrun_command(nproc: int, args_file: Path) -> list[str]:
    """The torchrun command line: one node, `nproc` ranks, this module as the entry."""
    return [
        sys.executable, "-m", "torch.distributed.run", "--standalone",
        f"--nproc-per-node={nproc}", "-m", "dexforce_core.learn.launch", str(args_file),
    ]  # fmt: skip


def run_torchrun(
    kwargs: dict[str, Any], nproc: int, progress: Callable[[float, str], None]
) -> dict:
    """`train_policy(**kwargs)` on `nproc` ranks; rank 0's progress goes to `progress`;
    returns rank 0's summary. DexForceError when a rank fails."""
    out = Path(kwargs["out_dir"])
    out.mkdir(parents=True, exist_ok=True)
    args_file = out / ARGS_FILE
    args_file.write_text(json.dumps({k: _plain(v) for k, v in kwargs.items()}))
    env = dict(os.environ)
    env.setdefault("GLOO_SOCKET_IFNAME", "lo")
    env.setdefault("OMP_NUM_THREADS", str(kwargs.get("threads") or 1))
    summary: dict | None = None
    with tempfile.TemporaryFile("w+") as errors:
        proc = subprocess.Popen(
            torchrun_command(nproc, args_file), stdout=subprocess.PIPE, stderr=errors,
            text=True, env=env,
        )  # fmt: skip
        try:
            summary = _follow(proc.stdout, progress)
            code = proc.wait()
        finally:
            if proc.poll() is None:  # we were interrupted: take the ranks down with us
                proc.terminate()
                proc.wait(timeout=30)
            args_file.unlink(missing_ok=True)
        if code != 0 or summary is None:
            errors.seek(0)
            tail = "\n".join(errors.read().strip().splitlines()[-15:])
            raise DexForceError(f"distributed training ({nproc} ranks) failed ({code}): {tail}")
    return summary


def _follow(stream: Any, progress: Callable[[float, str], None]) -> dict | None:
    summary = None
    for line in stream:
        if not line.startswith(PREFIX):
            log.info("%s", line.rstrip())
            continue
        message = json.loads(line[len(PREFIX) :])
        if "summary" in message:
            summary = message["summary"]
        else:
            progress(message["fraction"], message["message"])
    return summary


def _plain(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _emit(message: dict) -> None:
    print(PREFIX + json.dumps(message), flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """A rank's entry point (torchrun sets RANK, WORLD_SIZE, LOCAL_RANK, MASTER_*)."""
    import torch
    import torch.distributed as tdist

    from dexforce_core.learn.distributed import backend_for
    from dexforce_core.learn.runs import train_policy
    from dexforce_core.learn.train import TrainCfg

    (args_file,) = argv if argv is not None else sys.argv[1:]
    kwargs = json.loads(Path(args_file).read_text())
    local_rank = int(os.environ.get("LOCAL_RANK", 0))
    device = TrainCfg(device=kwargs.get("device", "auto")).resolve_device(local_rank)
    if device.type == "cuda":
        torch.cuda.set_device(device)
    tdist.init_process_group(backend_for(device))
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    main_rank = tdist.get_rank() == 0
    try:
        summary = train_policy(
            **kwargs,
            progress=(lambda f, m: _emit({"fraction": f, "message": m})) if main_rank else None,
            should_stop=stop.is_set,
        )
        if main_rank:
            _emit({"summary": summary})
    finally:
        tdist.destroy_process_group()
    return 0


if __name__ == "__main__":
    sys.exit(main())
