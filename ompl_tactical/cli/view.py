"""``ompl-tactical view``: the interactive 3-D page of a run, written or served on 127.0.0.1."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ConfigError, OutputError
from ._common import say

__all__ = ["run"]


def run(args) -> int:
    """Write ``--html FILE``, or serve the page on 127.0.0.1:``--port`` until Ctrl-C."""
    from ..view import DEFAULT_MAX_POINTS, render_page, write_page

    max_points = DEFAULT_MAX_POINTS if args.max_points is None else args.max_points
    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise OutputError(f"{run_dir}: not a directory (RUN_DIR is the --out of plan, demo or simulate)")
    if args.html:
        html = write_page(run_dir, args.html, max_points)
        say(f"wrote {html} ({html.stat().st_size / 1e6:.1f} MB): open it in any browser")
        return 0
    if not (0 <= args.port <= 65535):
        raise ConfigError(f"`--port` must be in [0, 65535], got {args.port}")
    page = render_page(run_dir, max_points).encode("utf-8")
    return _serve(page, args.port, open_browser=not args.no_browser)


def _serve(page: bytes, port: int, open_browser: bool = True) -> int:
    """Serve ``page`` at http://127.0.0.1:PORT/ (loopback only) until Ctrl-C."""
    import http.server

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (http.server's name)
            if self.path == "/favicon.ico":  # no icon: say so without an error in the console
                self.send_response(204)
                self.end_headers()
                return
            if self.path not in ("/", "/index.html"):
                self.send_error(404)
                return
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(page)))
            self.end_headers()
            self.wfile.write(page)

        def log_message(self, *args):  # quiet by default
            pass

    try:
        server = http.server.ThreadingHTTPServer(("127.0.0.1", port), Handler)
    except OSError as exc:
        raise OutputError(f"cannot serve on 127.0.0.1:{port} ({exc.strerror}): choose another --port") from None
    url = f"http://127.0.0.1:{server.server_address[1]}/"
    say(f"serving the view at {url} (Ctrl-C stops)")
    if open_browser:
        import webbrowser

        webbrowser.open(url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        say("stopped")
    finally:
        server.server_close()
    sys.stdout.flush()
    return 0
