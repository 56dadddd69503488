"""``bench live --load``: the live loop's deadlines under the studio's full load.

For each robot (``dual_panda`` on ``velocity_qp``, ``g1`` on ``acceleration_tsid``) and
each place the loop runs (``process``: its own process; ``thread``: a thread of the
server), a real ``wbc-studio serve`` is started and loaded as a user would: four
viewer sockets on the scene, 20 API requests per second, a fit job and an optimize
job. The loop's own timing (``GET /api/controller/timing``) over the loaded window
gives, per case: the compute time per cycle (``median_us``, ``p99_us``), the start
lateness after each deadline (``jitter_p50_us``, ``jitter_p99_us``) and
``deadlines_kept``, the fraction of cycles that started and finished within their
period.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

#: (robot, live scene, live solver) of each case
CASES = (("dual_panda", "velocity_qp", "qp"), ("g1", "acceleration_tsid", "qp"))
IMPLS = ("process", "thread")
VIEWERS = 4
REQUESTS_PER_S = 20.0


class Viewer(threading.Thread):
    """A scene socket client that only counts what the server pushes."""

    def __init__(self, url: str, headers: dict[str, str] | None = None):
        import msgspec
        import viser
        from websockets.sync.client import connect

        super().__init__(daemon=True)
        self.ws = connect(
            url,
            subprotocols=[f"viser-v{viser.__version__}"],
            max_size=None,
            additional_headers=headers,
        )
        # viser registers a client with its first camera message, as a browser sends it
        self.ws.send(
            msgspec.msgpack.encode(
                {
                    "type": "ViewerCameraMessage",
                    "wxyz": [1.0, 0.0, 0.0, 0.0],
                    "position": [1.9, -1.1, 1.9],
                    "fov": 1.3,
                    "near": 0.01,
                    "far": 100.0,
                    "image_height": 600,
                    "image_width": 800,
                    "look_at": [0.35, 0.0, 1.0],
                    "up_direction": [0.0, 0.0, 1.0],
                }
            )
        )
        self.messages = 0
        self.bytes = 0
        self.stop = threading.Event()

    def run(self):
        while not self.stop.is_set():
            try:
                msg = self.ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:
                return
            self.messages += 1
            self.bytes += len(msg)

    def close(self) -> None:
        """Stop reading and close the socket."""
        self.stop.set()
        self.join(2.0)
        self.ws.close()


def _free_port() -> int:
    from server.rerun_hub import free_port

    return free_port()


class _Server:
    """``wbc-studio serve`` in a child process, on free ports, for one case."""

    def __init__(self, data_dir: Path, robot: str, impl: str):
        self.port, self.viser_port = _free_port(), _free_port()
        cmd = [
            sys.executable,
            "-m",
            "server.cli",
            "serve",
            "--port",
            str(self.port),
            "--viser-port",
            str(self.viser_port),
            "--data-dir",
            str(data_dir),
            "--robot",
            robot,
            "--loop",
            impl,
            "--max-jobs",
            "2",
            "--no-rerun",
        ]
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        self.log = tempfile.TemporaryFile()
        self.process = subprocess.Popen(cmd, env=env, stdout=self.log, stderr=subprocess.STDOUT)
        self.url = f"http://127.0.0.1:{self.port}"

    def wait_ready(self, client, timeout: float = 300.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                self.log.seek(0)
                raise RuntimeError(f"serve ended: {self.log.read().decode()[-2000:]}")
            try:
                if client.get("/api/health").status_code == 200:
                    return
            except Exception:  # not listening yet
                pass
            time.sleep(0.5)
        raise RuntimeError("serve did not answer /api/health in time")

    def tail(self, chars: int = 3000) -> str:
        """The end of the server's output."""
        self.log.seek(0)
        return self.log.read().decode(errors="replace")[-chars:]

    def stop(self) -> None:
        from server.rerun_hub import terminate

        terminate(self.process, 30.0)
        self.log.close()


def _drive_api(client, stop: threading.Event, frame: str, statuses: list) -> None:
    """Requests at ``REQUESTS_PER_S``: state reads, target moves, health, job lists."""
    import numpy as np

    home = np.array(client.get("/api/controller").json()["targets"][frame]["position"])
    period = 1.0 / REQUESTS_PER_S
    k = 0
    next_t = time.monotonic()
    while not stop.is_set():
        kind = k % 4
        if kind == 0:
            r = client.get("/api/controller")
        elif kind == 1:
            offset = 0.03 * np.array([np.cos(k / 20), np.sin(k / 20), 0.0])
            r = client.put(
                f"/api/controller/targets/{frame}", json={"position": (home + offset).tolist()}
            )
        elif kind == 2:
            r = client.get("/api/health")
        else:
            r = client.get("/api/jobs")
        statuses.append(r.status_code)
        k += 1
        next_t += period
        stop.wait(max(0.0, next_t - time.monotonic()))


def _start_jobs(client) -> list[str]:
    """A fit and an optimize job on the example session (they load the CPUs)."""
    sessions = [s for s in client.get("/api/sessions").json() if s["n_models"] > 0]
    sid = sessions[0]["id"]
    model = client.get(f"/api/sessions/{sid}/models").json()[0]
    fit = client.post(
        f"/api/sessions/{sid}/models/fit", json={"grid": {"n_components": [3, 5]}, "n_samples": 60}
    )
    opt = client.post(
        f"/api/sessions/{sid}/optimize",
        json={"model_id": model["id"], "popsize": 8, "generations": 20, "steps": 100},
    )
    for r in (fit, opt):
        if r.status_code != 202:
            raise RuntimeError(f"job refused: {r.status_code} {r.text}")
    return [fit.json()["id"], opt.json()["id"]]


def measure(data_dir: Path, robot: str, scene: str, solver: str, impl: str, seconds: float):
    """One loaded case: the loop's timing over ``seconds`` of load."""
    import httpx

    from server.security import CLIENT_HEADER

    # the machine's load (1, 5, 15 min) before this case adds its own: quiet is below 1
    load_average = [round(x, 2) for x in os.getloadavg()]
    server = _Server(data_dir, robot, impl)
    viewers: list[Viewer] = []
    stop = threading.Event()
    try:
        # the header the page sends with state changes (cross-site requests lack it)
        client = httpx.Client(base_url=server.url, timeout=60, headers={CLIENT_HEADER: "1"})
        server.wait_ready(client)
        # from the default posture (a floating base on its feet), straight into the scene
        client.post("/api/controller/reset")
        r = client.put("/api/controller/scene", json={"scene": scene, "solver": solver})
        if r.status_code != 200:
            raise RuntimeError(f"{robot}: {scene} + {solver} refused: {r.text}")
        # through the studio's port, as the page: viser's own port wants its token
        viewers = [Viewer(f"ws://127.0.0.1:{server.port}/viser") for _ in range(VIEWERS)]
        for v in viewers:
            v.start()
        frame = client.get("/api/controller").json()["driven_frames"][0]
        jobs = _start_jobs(client)
        time.sleep(2.0)  # the job processes start
        since = client.get("/api/controller/timing").json()["cycles"]
        statuses: list[int] = []
        driver = threading.Thread(target=_drive_api, args=(client, stop, frame, statuses))
        driver.start()
        time.sleep(seconds)
        stop.set()
        driver.join(10)
        timing = client.get("/api/controller/timing", params={"since": since}).json()
        job_states = [client.get(f"/api/jobs/{j}").json()["state"] for j in jobs]
        health = client.get("/api/health").json()
    except Exception as exc:
        raise RuntimeError(f"{robot}/{impl}: {exc}\nserver log:\n{server.tail()}") from exc
    finally:
        stop.set()
        for v in viewers:
            v.close()
        server.stop()
    return {
        "case": f"live-load/{robot}",
        "impl": impl,
        "median_us": timing["compute_median_us"],
        "p99_us": timing["compute_p99_us"],
        "n": timing["n"],
        "deadlines_kept": timing["deadlines_kept"],
        "jitter_p50_us": timing["lateness_p50_us"],
        "jitter_p99_us": timing["lateness_p99_us"],
        "scheduling": timing["scheduling"],
        "load_average": load_average,
        "scene": scene,
        "solver": solver,
        "rate_hz": health["loop_rate_hz"],
        "seconds": seconds,
        "viewers": VIEWERS,
        "api_requests": len(statuses),
        "api_errors": sum(1 for s in statuses if s >= 400),
        "jobs_running_at_end": health["jobs_running"],
        "job_states": job_states,
        "viewer_messages": [v.messages for v in viewers],
    }


def run(quick: bool = False) -> dict:
    """Every (robot, impl) case under load; ``quick`` shortens each window."""
    seconds = 10.0 if quick else 30.0
    cases = []
    with tempfile.TemporaryDirectory() as tmp:
        data_dir = Path(tmp) / "data"  # seeded once with the example session, then reused
        for robot, scene, solver in CASES:
            for impl in IMPLS:
                cases.append(measure(data_dir, robot, scene, solver, impl, seconds))
    return {"benchmark": "live-load", "cases": cases}
