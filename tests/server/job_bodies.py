"""Job bodies used by the server tests (imported by the spawned job processes)."""

import time


def count(params, ctx):
    n = params["n"]
    for i in range(n):
        ctx.check_cancel()
        time.sleep(0.02)
        ctx.progress((i + 1) / n, f"step {i + 1}/{n}")
    return {"total": sum(range(n))}


def forever(params, ctx):
    while True:
        ctx.check_cancel()
        ctx.progress(0.5, "waiting")
        time.sleep(0.02)


def deaf(params, ctx):
    while True:  # never polls cancel: only terminate() stops it
        time.sleep(0.05)


def boom(params, ctx):
    raise ValueError("bad things")


def logs(params, ctx):
    """Log a few scalars to the job's rerun recording, as the fit and optimize jobs do."""
    import rerun as rr

    rec = ctx.rerun()
    for k in range(params["n"]):
        rec.set_time("step", sequence=k)
        rec.log("score", rr.Scalars(float(k) ** 0.5))
        ctx.progress((k + 1) / params["n"], f"logged {k + 1}")
    return {"logged": params["n"]}
