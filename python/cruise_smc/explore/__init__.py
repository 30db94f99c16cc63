"""The phase-plane explorer: ``cruise-smc explore`` in the browser, or :func:`show` in a
notebook (needs ``pip install 'cruise_smc[explore]'``: Bokeh).

Parameters by sliders and boxes (axis or physical units) with the Theorem 5 condition checked
live; the basins Γr, Γl and T shaded with the γ boundary curves and the sliding lines; a click
runs the exact trajectory from that start, events marked by kind; time plots of x1, x2, u and
V_d and the outcome table of the selected run; the digital implementation drawn over it;
exports of the events (CSV), the view (PNG) and the parameters (a ``cruise-smc sweep`` TOML).
Everything is served by the local Bokeh server from the installed packages: the page loads
nothing from the network. The computations are in :mod:`cruise_smc.explore.model`.
"""

from __future__ import annotations

import socket
import webbrowser
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from bokeh.application import Application

__all__ = ["application", "serve", "show"]


def _bokeh() -> None:
    try:
        import bokeh  # noqa: F401
    except ImportError as exc:
        raise ImportError("the explorer needs Bokeh: pip install 'cruise_smc[explore]'") from exc


def application() -> Application:
    """The explorer as a Bokeh :class:`~bokeh.application.Application` (one
    :class:`~cruise_smc.explore.app.Explorer` per session)."""
    _bokeh()
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler

    from .app import make_document

    return Application(FunctionHandler(make_document))


def serve(
    port: int = 5006,
    host: str = "127.0.0.1",
    *,
    open_browser: bool = True,
    announce: Callable[[str], None] = print,
) -> int:
    """Serve the explorer at ``http://host:port/`` until Ctrl-C (then return 0).

    ``port=0`` takes a free port; ``announce`` is given the URL once the server listens.
    Browser connections are accepted for the names of ``host`` (``localhost`` and
    ``127.0.0.1`` alike); with ``host="0.0.0.0"`` (every interface) for any name.
    BokehJS is served by this server from the installed Bokeh (``resources="server"``,
    whatever ``BOKEH_RESOURCES`` says).

    Raises
    ------
    ImportError
        Bokeh is not installed.
    OSError
        The address cannot be bound (port in use).
    """
    _bokeh()
    from bokeh.server.server import Server
    from bokeh.settings import settings

    settings.resources.set_value("server")
    port = _free_port(host) if port == 0 else _check_port(host, port)
    bracketed = f"[{host}]" if ":" in host else host  # an IPv6 address in a URL
    if host in ("0.0.0.0", "::", ""):
        names = {"*"}  # every address of this machine: any name the browser uses for it
    elif host in ("localhost", "127.0.0.1"):
        names = {"localhost", "127.0.0.1"}
    else:
        names = {bracketed}
    server = Server(
        {"/": application()},
        port=port,
        address=host,
        allow_websocket_origin=sorted(n if n == "*" else f"{n}:{port}" for n in names),
        num_procs=1,
    )
    url = f"http://{bracketed}:{server.port}/"
    server.start()
    announce(url)
    if open_browser:
        server.io_loop.add_callback(webbrowser.open, url)
    try:
        server.io_loop.start()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
        server.io_loop.close(all_fds=False)
    return 0


def _free_port(host: str) -> int:
    """A port that is free on ``host`` now (the OS's choice for port 0)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as sock:
        sock.bind((host, 0))
        port: int = sock.getsockname()[1]
    return port


def _check_port(host: str, port: int) -> int:
    """``port`` when it can be bound on ``host`` (before the server tries: tornado leaves a
    socket open when its bind fails).

    Raises
    ------
    OSError
        Naming the address and the reason (``Address already in use``).
    """
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds
        try:
            sock.bind((host, port))
        except OSError as exc:
            raise OSError(f"cannot serve on {host}:{port}: {exc.strerror or exc}") from exc
    return port


def show(notebook_url: str = "localhost:8888", **kwargs: Any) -> None:
    """Embed the explorer in a Jupyter notebook (run from a cell): BokehJS is loaded inline,
    the app runs on a Bokeh server inside the kernel. ``notebook_url`` is the notebook
    server's address, as :func:`bokeh.io.show` takes it; ``kwargs`` go to it.

    Raises
    ------
    ImportError
        Bokeh is not installed.
    """
    _bokeh()
    from bokeh.io import output_notebook
    from bokeh.io import show as bokeh_show
    from bokeh.resources import INLINE

    output_notebook(resources=INLINE, hide_banner=True)
    bokeh_show(application(), notebook_url=notebook_url, **kwargs)
