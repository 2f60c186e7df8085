"""Real-browser check of Planner Arena on a fresh benchmark database (``make arena``).

What it does, in order:

1. runs ``ompl-tactical benchmark`` on the built-in world (mission 5, kinematics none, A*, A* +
   shortcut, RRT*, BIT*, ``--simplify``, 3 runs x 2 s: Planner Arena 1.0.1's progress smoother
   crashes on planners with a handful of progress rows, as very short runs give) into ``OUT/benchmark``, or
   takes the database given with ``--db``;
2. starts Planner Arena (pip ``plannerarena``, a Shiny for Python app) on 127.0.0.1 with that
   database (its ``DATABASE`` variable);
3. opens it in headless Chromium (Debian's ``/usr/bin/chromium``, driven by Playwright), plots
   **every** run attribute of the "Overall performance" tab in turn, the "Progress" tab's
   ``best cost`` with every planner ticked (A* included) and the "Database info" tab;
4. saves screenshots (``performance_solution_cost.png``, ``performance_time.png``,
   ``progress_best_cost.png``, ``database_info.png``) in ``OUT``;
5. checks the progress plot on a copy of the database without the experiment properties:
   Planner Arena 1.0.1's progress tab fails on any database that has them (it filters on
   columns it did not join, ``progress.py``); on the real database that exact failure is
   expected and printed as a note, any other is an error;
6. fails (exit 1, the reasons listed) on any Shiny output error, any JavaScript exception, any
   failed request to the local server (outside requests, e.g. the page's analytics script, are
   refused by a closed network and are not counted), a plot that does not render, a server
   traceback, or a database whose experiment name, properties or A* progress rows are missing.

    python benchmarks/planner_arena.py [--out out/arena] [--db FILE] [--time 2] [--runs 3]
        [--bench-python .venv/bin/python]

It runs in its own environment (``make arena`` makes ``.venv-arena`` from
``planner_arena.requirements.txt``); the benchmark runs with the project's Python.
"""

from __future__ import annotations

import argparse
import os
import socket
import sqlite3
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

from playwright.sync_api import TimeoutError as PlaywrightTimeout

CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
# The closed network refuses Chromium's background connections, many at a time; these flags
# keep it from trying (see the machine notes).
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
# A picture plannerarena 1.0.1's help page links and its wheel does not ship: noted, not failed.
MISSING_ASSETS = ("/ompl-vamp-mbm.gif",)
SCREENSHOTS = {("performance", "solution cost"): "performance_solution_cost.png",
               ("performance", "time"): "performance_time.png",
               ("progress", "best cost"): "progress_best_cost.png"}


def fresh_database(out: Path, time_s: float, runs: int, python: str) -> Path:
    """Run our benchmark CLI (with the project's ``python``) into ``out/benchmark``; return its
    database."""
    bench = out / "benchmark"
    cmd = [python, "-m", "ompl_tactical", "benchmark", "--mission", "mission5", "--kinematics", "none",
           "--planners", "astar,astar_shortcut,RRTstar,BITstar", "--simplify", "--time", f"{time_s:g}",
           "--runs", str(runs), "--out", str(bench)]
    print("running:", " ".join(cmd[2:]), flush=True)
    subprocess.run(cmd, check=True)
    return bench / "benchmark.db"


def check_database(db: Path) -> list[str]:
    """What Planner Arena needs from the database and the issue asks of it."""
    problems = []
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        cols = [r[1] for r in con.execute("PRAGMA table_info(experiments)")]
        exp = dict(zip(cols, con.execute("SELECT * FROM experiments").fetchone()))
        for key in ("mu1", "mu2", "mu3", "mission", "map", "kinematics", "objective"):
            if key not in exp:
                problems.append(f"{db}: experiment property {key!r} missing")
        if not exp.get("name") or exp["name"].startswith("("):
            problems.append(f"{db}: experiment name {exp.get('name')!r} (cut by OMPL's log reader?)")
        n_astar = con.execute(
            "SELECT COUNT(*) FROM progress JOIN runs ON progress.runid = runs.id JOIN plannerConfigs ON "
            "runs.plannerid = plannerConfigs.id WHERE plannerConfigs.name LIKE '%TacticalAStar'").fetchone()[0]
        if n_astar == 0:
            problems.append(f"{db}: no progress rows for A*")
    finally:
        con.close()
    return problems


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_arena(db: Path, port: int, log_path: Path) -> subprocess.Popen:
    env = dict(os.environ, DATABASE=str(db.resolve()))
    log = open(log_path, "w")
    proc = subprocess.Popen([sys.executable, "-m", "shiny", "run", "--host", "127.0.0.1", "--port", str(port),
                             "plannerarena.app:app"], env=env, stdout=log, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"Planner Arena exited at start (rc {proc.returncode}); see {log_path}")
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2)
            return proc
        except (urllib.error.URLError, OSError):
            time.sleep(0.3)
    proc.terminate()
    raise SystemExit(f"Planner Arena did not answer on port {port} within 60 s; see {log_path}")


class Page:
    """The Planner Arena page and what went wrong on it."""

    def __init__(self, page, port: int):
        self.page, self.port, self.errors, self.notes = page, port, [], set()
        page.on("pageerror", lambda e: self.errors.append(f"JavaScript exception: {e}"))
        page.on("requestfailed", self._request_failed)
        page.on("response", self._response)

    def _local(self, url: str) -> bool:
        u = urlparse(url)
        return u.hostname == "127.0.0.1" and u.port == self.port

    def _request_failed(self, request):
        if self._local(request.url):
            self.errors.append(f"request failed: {request.url} ({request.failure})")

    def _response(self, response):
        if not self._local(response.url) or response.status < 400 or response.url.endswith("/favicon.ico"):
            return
        if response.status == 404 and response.url.endswith(MISSING_ASSETS):
            self.notes.add(f"{urlparse(response.url).path} is missing from the plannerarena wheel (its help page "
                           "shows it)")
            return
        self.errors.append(f"HTTP {response.status}: {response.url}")

    def idle(self, timeout_s: float = 60.0):
        """Wait until Shiny has no pending work: no ``shiny-busy`` class, no visible output
        recalculating (outputs on hidden tabs stay 'recalculating' until shown)."""
        self.page.wait_for_timeout(200)
        self.page.wait_for_function(
            "() => !document.documentElement.classList.contains('shiny-busy') && "
            "Array.from(document.querySelectorAll('.recalculating')).every(e => e.offsetParent === null)",
            timeout=timeout_s * 1000)

    def shiny_errors(self, where: str):
        for text in self.page.eval_on_selector_all(
                ".shiny-output-error", "es => es.filter(e => e.offsetParent !== null && "
                "!e.classList.contains('shiny-output-error-silent')).map(e => e.id + ': ' + e.innerText.trim())"):
            self.errors.append(f"Shiny error ({where}): {text}")
        if self.page.query_selector("#shiny-disconnected-overlay"):
            self.errors.append(f"Shiny disconnected ({where})")

    def plot_shown(self, selector: str, where: str) -> bool:
        """Whether the plot shows a decoded, non-empty picture (its error recorded if not)."""
        output = self.page.query_selector(selector)
        if output is None:
            self.errors.append(f"plot {selector} missing ({where})")
            return False
        if "shiny-output-error" in (output.get_attribute("class") or ""):
            return False  # recorded by shiny_errors
        try:
            img = self.page.wait_for_selector(f"{selector} img", timeout=60000)
        except PlaywrightTimeout:
            self.errors.append(f"plot {selector} never appeared ({where})")
            return False
        if min(img.evaluate("e => [e.naturalWidth, e.naturalHeight]")) <= 0:
            self.errors.append(f"plot {selector} is empty ({where})")
            return False
        return True

    def choose(self, tab: str, attribute: str) -> bool:
        self.page.select_option(f"#{tab}-attribute", attribute)
        self.idle()
        self.shiny_errors(f"{tab}: {attribute}")
        return self.plot_shown(f"#{tab}-plot", f"{tab}: {attribute}")

    def tick_all_planners(self, tab: str) -> list[str]:
        boxes = self.page.query_selector_all(f"#{tab}-planners input[type=checkbox]")
        for box in boxes:
            if not box.is_checked():
                box.check()
                self.idle()
        return [b.get_attribute("value") for b in boxes]

    def open_tab(self, value: str, ready: str) -> None:
        self.page.click(f"a[data-value={value}]")
        self.page.wait_for_selector(ready, timeout=60000)
        self.idle()


def options(page, selector: str) -> list[str]:
    return page.eval_on_selector(selector, "e => Array.from(e.options).map(o => o.value)")


def check_performance(arena: Page, out: Path) -> None:
    """Every run attribute plotted in turn; the named ones saved."""
    page = arena.page
    planners = arena.tick_all_planners("performance")
    attributes = options(page, "#performance-attribute")
    print(f"  performance tab: {len(attributes)} run attributes, planners {', '.join(planners)}", flush=True)
    for attribute in attributes:
        if arena.choose("performance", attribute) and ("performance", attribute) in SCREENSHOTS:
            page.screenshot(path=str(out / SCREENSHOTS["performance", attribute]), full_page=True)
    for key in SCREENSHOTS:
        if key[0] == "performance" and key[1] not in attributes:
            arena.errors.append(f"run attribute {key[1]!r} missing from the database")


def check_progress(arena: Page, out: Path | None) -> None:
    """The progress tab's ``best cost`` with every planner ticked; A* must be among them."""
    page = arena.page
    arena.open_tab("progress", "#progress-attribute")
    planners = arena.tick_all_planners("progress")
    if not any(p.endswith("TacticalAStar") for p in planners):
        arena.errors.append(f"A* not among the progress tab's planners {planners}")
    attributes = options(page, "#progress-attribute")
    if "best cost" not in attributes:
        arena.errors.append(f"progress attribute 'best cost' missing (have {attributes})")
        return
    if arena.choose("progress", "best cost") and arena.plot_shown("#progress-plot_num_measurements", "progress"):
        if out is not None:
            page.screenshot(path=str(out / SCREENSHOTS["progress", "best cost"]), full_page=True)


def session(port: int, work) -> tuple[list[str], set[str]]:
    """Open Planner Arena on ``port`` in headless Chromium and run ``work(arena)``; the errors
    and the notes."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            arena = Page(browser.new_page(viewport={"width": 1400, "height": 1100}), port)
            arena.page.goto(f"http://127.0.0.1:{port}/", wait_until="load")
            try:
                arena.page.wait_for_selector("#performance-attribute", timeout=60000)
                arena.idle()
                work(arena)
            except PlaywrightTimeout as exc:
                arena.errors.append(f"the page stopped answering: {str(exc).splitlines()[0]}")
            return arena.errors, arena.notes
        finally:
            browser.close()


def without_experiment_properties(db: Path, copy: Path) -> Path:
    """A copy of ``db`` whose experiments table keeps only OMPL's own columns.

    Planner Arena 1.0.1's progress tab filters the progress rows on every experiment property
    after joining only the runs' id and planner to them (progress.py), so on any database with
    experiment properties it fails (polars ColumnNotFoundError). The copy lets the progress plot
    itself be checked; the real database's failure is checked to be exactly that bug.
    """
    import shutil

    shutil.copyfile(db, copy)
    con = sqlite3.connect(copy)
    try:
        cols = [r[1] for r in con.execute("PRAGMA table_info(experiments)")]
        for col in cols[cols.index("setup") + 1:]:
            con.execute(f'ALTER TABLE experiments DROP COLUMN "{col}"')
        con.commit()
    finally:
        con.close()
    return copy


KNOWN_PROGRESS_BUG = "polars.exceptions.ColumnNotFoundError: unable to find column"


def serve_and_check(db: Path, work, tmp: Path, name: str) -> tuple[list[str], set[str], str]:
    port = free_port()
    log_path = tmp / f"{name}.log"
    server = start_arena(db, port, log_path)
    try:
        errors, notes = session(port, work)
    finally:
        server.terminate()
        server.wait(timeout=30)
    return errors, notes, log_path.read_text(errors="replace")


def tracebacks(log: str) -> list[str]:
    """The exception line (``module.Error: message``) of every traceback in a server log."""
    found = []
    for part in log.split("Traceback (most recent call last):")[1:]:
        lines = [line for line in part.splitlines() if line.strip()]
        found.append(next((line for line in lines if not line[0].isspace()), lines[-1] if lines else ""))
    return found


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/arena"), help="screenshots and the fresh benchmark")
    ap.add_argument("--db", type=Path, help="an existing benchmark database instead of a fresh one")
    ap.add_argument("--time", type=float, default=2.0, help="seconds per run of the fresh benchmark")
    ap.add_argument("--runs", type=int, default=3, help="runs per planner of the fresh benchmark")
    ap.add_argument("--bench-python", default=sys.executable,
                    help="the Python of the project's environment, which runs the benchmark (make arena: .venv)")
    args = ap.parse_args(argv)
    if not Path(CHROMIUM).exists():
        print(f"error: {CHROMIUM} not found: install Debian's chromium (make arena does) or set CHROMIUM",
              file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    db = args.db if args.db is not None else fresh_database(args.out, args.time, args.runs, args.bench_python)
    if not db.is_file():
        print(f"error: {db}: no such database", file=sys.stderr)
        return 2
    errors = check_database(db)
    notes: set[str] = set()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        print(f"Planner Arena on {db}", flush=True)

        def on_the_database(arena: Page) -> None:
            check_performance(arena, args.out)
            arena.open_tab("database_info", "#database_info-benchmark_info")
            arena.shiny_errors("database info")
            arena.page.screenshot(path=str(args.out / "database_info.png"), full_page=True)
            check_progress(arena, None)

        page_errors, page_notes, log = serve_and_check(db, on_the_database, tmp, "arena")
        notes |= page_notes
        last_lines = tracebacks(log)
        known = bool(last_lines) and all(KNOWN_PROGRESS_BUG in line for line in last_lines)
        if known:  # the progress tab's upstream bug, and nothing else: expected, noted
            page_errors = [e for e in page_errors if "progress" not in e]
            notes.add(f"Planner Arena's progress tab on this database: {last_lines[0].split('; valid columns')[0]} (upstream bug of "
                         "plannerarena 1.0.1 on any database with experiment properties; checked on a copy without)")
        else:
            errors += [f"server: {line}" for line in last_lines]
        errors += page_errors
        copy = without_experiment_properties(db, tmp / "without_properties.db")
        print("Planner Arena's progress tab on a copy without experiment properties", flush=True)
        page_errors, page_notes, log = serve_and_check(copy, lambda arena: check_progress(arena, args.out), tmp,
                                                       "progress")
        notes |= page_notes
        errors += page_errors + [f"server (progress copy): {line}" for line in tracebacks(log)]
    for note in sorted(notes):
        print("note: " + note)
    if errors:
        print(f"Planner Arena check FAILED ({len(errors)}):", file=sys.stderr)
        for e in errors:
            print("  " + e, file=sys.stderr)
        return 1
    shots = sorted(p.name for p in args.out.glob("*.png"))
    print(f"Planner Arena check passed: no Shiny or page error; screenshots in {args.out}: {', '.join(shots)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
