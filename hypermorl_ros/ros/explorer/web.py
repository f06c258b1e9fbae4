"""
The explorer's HTTP side: the page, its JSON API and the live channel (aiohttp).

Routes (every error is a 4xx or 5xx with ``{"error": "one line"}``; the robot keeps running):

* ``GET /``: the page; ``GET /static/NAME``: its script and style, and plotly.js from the
  installed ``plotly`` package (the page needs no network beyond this server);
* ``GET /api/model``: problem, objective names, model file and its SHA-256, dense-grid status;
* ``GET /api/front``: the evaluated front (preferences and objectives);
* ``GET /api/state``: active and requested preference, sim time, running and finished
  episodes' objectives (a finished one's ``steps`` and ``fell`` are null while unknown), the
  prediction at the active preference, node and renderer status;
* ``POST /api/preference`` ``{"preference": [0.8, 0.2]}``: publish it (normalized), again every
  second until the controller confirms it; the answer's ``delivery`` says whether it has
  (``confirmed``, or ``pending`` with why), as ``GET /api/state``'s does after;
* ``POST /api/target`` ``{"constraints": [{"objective": "speed", "min": 3000}],
  "maximize": "jump height"}``: the best grid preference, ``{"preference", "predicted",
  "feasible"}``;
* ``GET /api/live``: a WebSocket that pushes the state (JSON text, 10 per second) and each new
  robot frame (a binary JPEG message).

A fault of the server itself is a 500 with the same ``{"error": ...}`` and is logged.
"""

from __future__ import annotations

import asyncio
import functools
import logging
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from aiohttp import WSCloseCode, WSMsgType, web

from hypermorl_ros.evaluation.targets import Constraint
from hypermorl_ros.core.model_file import HyperMORLModel
from hypermorl_ros.ros.explorer.front import FrontFailed, FrontNotReady, FrontStore
from hypermorl_ros.ros.explorer.watcher import RobotView, Watcher
from hypermorl_ros.core.preferences import PreferenceError, validate_preference

PAGE = Path(__file__).resolve().parent / "page"
STATE_PERIOD_S = 0.1
FRAME_POLL_S = 1.0 / 60
MAX_BODY_BYTES = 64 * 1024
# How long POST /api/preference waits for the controller's confirmation before it answers.
CONFIRM_WAIT_S = 1.0


@dataclass
class Explorer:
    """Everything the routes read: the model, its front, the watcher node and the robot view."""

    model: HyperMORLModel
    model_path: Path
    model_sha256: str
    origin: str
    real_time: bool
    attached: bool
    front: FrontStore
    watcher: Watcher
    view: RobotView

    def state(self) -> dict:
        state = self.watcher.snapshot()
        state["predicted"] = self.front.predicted(state["preference"])
        state["robot_view"] = self.view.stats()
        state["dense_grid"] = self.front.status()
        return state


EXPLORER = web.AppKey("explorer", Explorer)
SOCKETS = web.AppKey("sockets", set)  # the open live channels, closed at shutdown


class ApiError(Exception):
    """A request the API refuses: an HTTP status and a one-line reason."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


@web.middleware
async def json_errors(request: web.Request, handler) -> web.StreamResponse:
    """Turn every refusal, aiohttp's own included, into ``{"error": "..."}``."""
    try:
        return await handler(request)
    except ApiError as exc:
        return web.json_response({"error": str(exc)}, status=exc.status)
    except web.HTTPException as exc:
        if exc.status < 400:
            raise
        if exc.status == 404:
            message = f"no such page: {request.method} {request.path}"
        elif isinstance(exc, web.HTTPMethodNotAllowed):
            message = (f"{request.path} does not take {request.method}; it takes "
                       + ", ".join(sorted(exc.allowed_methods)))
        elif exc.status == 413:
            message = f"the request body is over {MAX_BODY_BYTES} bytes"
        else:
            message = exc.reason
        return web.json_response({"error": message}, status=exc.status)
    except Exception as exc:  # a bug: still one JSON line for the page, the trace in the log
        logging.getLogger("hypermorl_explorer").exception("%s %s", request.method,
                                                          request.path)
        return web.json_response({"error": f"internal error: {type(exc).__name__}: {exc}"},
                                 status=500)


def build_app(explorer: Explorer) -> web.Application:
    app = web.Application(middlewares=[json_errors], client_max_size=MAX_BODY_BYTES)
    app[EXPLORER] = explorer
    app[SOCKETS] = set()
    app.on_shutdown.append(_close_sockets)
    app.add_routes([
        web.get("/", index), web.get("/static/{name}", static),
        web.get("/api/model", get_model), web.get("/api/front", get_front),
        web.get("/api/state", get_state), web.post("/api/preference", post_preference),
        web.post("/api/target", post_target), web.get("/api/live", live),
    ])
    return app


# -- the page ---------------------------------------------------------------------------------

@functools.cache
def _static_files() -> dict[str, Path]:
    files = {path.name: path for path in PAGE.iterdir() if path.suffix in (".js", ".css")}
    files["plotly.min.js"] = Path(str(resources.files("plotly") / "package_data"
                                      / "plotly.min.js"))
    return files


async def index(request: web.Request) -> web.StreamResponse:
    return web.FileResponse(PAGE / "index.html")


async def static(request: web.Request) -> web.StreamResponse:
    path = _static_files().get(request.match_info["name"])
    if path is None:
        raise web.HTTPNotFound()
    return web.FileResponse(path)


# -- reading ----------------------------------------------------------------------------------

async def get_model(request: web.Request) -> web.Response:
    explorer = request.app[EXPLORER]
    model = explorer.model
    return web.json_response({
        "env_id": model.env_id, "objective_names": list(model.objective_names),
        "obj_dim": model.obj_dim, "model": str(explorer.model_path), "origin": explorer.origin,
        "model_sha256": explorer.model_sha256, "real_time": explorer.real_time,
        "attached": explorer.attached, "dense_grid": explorer.front.status()})


async def get_front(request: web.Request) -> web.Response:
    try:
        return web.json_response(request.app[EXPLORER].front.front())
    except FrontNotReady as exc:
        raise ApiError(503, str(exc)) from None
    except FrontFailed as exc:
        raise ApiError(500, str(exc)) from None


async def get_state(request: web.Request) -> web.Response:
    return web.json_response(request.app[EXPLORER].state())


# -- asking -----------------------------------------------------------------------------------

async def _json_object(request: web.Request) -> dict:
    try:
        body = await request.json()
    except ValueError as exc:
        raise ApiError(400, f"the body is not JSON ({exc})") from None
    if not isinstance(body, dict):
        raise ApiError(400, "the body must be a JSON object")
    return body


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


async def post_preference(request: web.Request) -> web.Response:
    explorer = request.app[EXPLORER]
    body = await _json_object(request)
    values = body.get("preference")
    if not isinstance(values, list) or not all(map(_is_number, values)):
        raise ApiError(400, 'expected {"preference": [w1, ..., wn]}, a list of numbers')
    try:
        preference = validate_preference(values, explorer.model.obj_dim)
    except PreferenceError as exc:
        raise ApiError(400, f"invalid preference {values}: {exc}") from None
    explorer.watcher.request_preference(preference)
    # A running controller confirms within a few control steps; the answer says whether it
    # did, and /api/state goes on saying so (the watcher publishes it again until it does).
    deadline = asyncio.get_running_loop().time() + CONFIRM_WAIT_S
    while (explorer.watcher.delivery()["state"] != "confirmed"
           and asyncio.get_running_loop().time() < deadline):
        await asyncio.sleep(0.02)
    return web.json_response({"requested": preference.tolist(),
                              "delivery": explorer.watcher.delivery()})


def _constraint(item) -> Constraint:
    if not isinstance(item, dict) or not isinstance(item.get("objective"), str):
        raise ApiError(400, 'each constraint is {"objective": NAME, "min": V and/or "max": V}')
    unknown = set(item) - {"objective", "min", "max"}
    if unknown:
        raise ApiError(400, f"constraint on {item['objective']!r}: unknown key(s) "
                       + ", ".join(sorted(unknown)))
    bounds = {}
    for key in ("min", "max"):
        value = item.get(key)
        if value is not None and not (_is_number(value) and math.isfinite(value)):
            raise ApiError(400, f"constraint on {item['objective']!r}: {key} must be a number")
        bounds[key] = None if value is None else float(value)
    return Constraint(item["objective"], **bounds)


async def post_target(request: web.Request) -> web.Response:
    explorer = request.app[EXPLORER]
    body = await _json_object(request)
    constraints, maximize = body.get("constraints", []), body.get("maximize")
    if not isinstance(constraints, list):
        raise ApiError(400, '"constraints" must be a list')
    if maximize is not None and not isinstance(maximize, str):
        raise ApiError(400, '"maximize" must be an objective name or null')
    parsed = [_constraint(item) for item in constraints]
    try:
        answer = explorer.front.target(parsed, maximize)
    except FrontNotReady as exc:
        raise ApiError(503, str(exc)) from None
    except FrontFailed as exc:
        raise ApiError(500, str(exc)) from None
    except ValueError as exc:  # unknown objective, min > max, no bound
        raise ApiError(400, str(exc)) from None
    return web.json_response(answer.to_dict())


# -- the live channel -------------------------------------------------------------------------

async def live(request: web.Request) -> web.WebSocketResponse:
    """Push the state every 100 ms and every new frame; the page sends nothing back."""
    explorer = request.app[EXPLORER]
    socket = web.WebSocketResponse(heartbeat=10.0)
    await socket.prepare(request)
    request.app[SOCKETS].add(socket)
    sender = asyncio.create_task(_push(socket, explorer))
    try:
        async for message in socket:
            if message.type == WSMsgType.ERROR:
                break
    finally:
        request.app[SOCKETS].discard(socket)
        sender.cancel()
        await asyncio.gather(sender, return_exceptions=True)
    return socket


async def _push(socket: web.WebSocketResponse, explorer: Explorer) -> None:
    loop = asyncio.get_running_loop()
    sent_frame, next_state = -1, 0.0
    try:
        while not socket.closed:
            if loop.time() >= next_state:
                await socket.send_json(explorer.state())
                next_state = loop.time() + STATE_PERIOD_S
            number, frame = explorer.view.latest()
            if frame is not None and number != sent_frame:
                await socket.send_bytes(frame)
                sent_frame = number
            await asyncio.sleep(FRAME_POLL_S)
    except ConnectionResetError:
        pass
    except Exception:  # a bug: the page sees the channel close and reconnects
        logging.getLogger("hypermorl_explorer").exception("live channel")
        await socket.close(code=WSCloseCode.INTERNAL_ERROR, message=b"internal error")


async def _close_sockets(app: web.Application) -> None:
    """At shutdown: close the live channels, which would otherwise hold the server open."""
    for socket in list(app[SOCKETS]):
        await socket.close(code=WSCloseCode.GOING_AWAY, message=b"the explorer stopped")
