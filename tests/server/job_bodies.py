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
