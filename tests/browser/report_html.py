"""report.html in a real browser: headless Chromium (Debian's) opens the page from disk.

Checks: no console errors or uncaught exceptions; the headline heat map and a
drill-down frame are drawn, and their screenshots are not blank; choosing another scene
and moving the frame slider change the drawing (read back through the DOM).

    python tests/browser/report_html.py REPORT_HTML [--screenshots DIR]

Exits 1 with the failed checks listed; 2 when the page or the browser is missing.
"""

import argparse
import base64
import pathlib
import sys

from playwright.sync_api import sync_playwright

CHROMIUM = "/usr/bin/chromium"
# No background connections: this machine's network is closed (see the env notes).
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

# Share of pixels that must differ from the most common colour, and how many distinct
# colours a drawn screenshot must hold (a blank one has one or two).
MIN_INKED = 0.02
MIN_COLOURS = 8


def ink(page, png: bytes) -> tuple[float, int]:
    """(share of pixels unlike the most common one, distinct colours) of a PNG,
    measured by the browser itself on a canvas."""
    url = "data:image/png;base64," + base64.b64encode(png).decode()
    return tuple(
        page.evaluate(
            """async (url) => {
              const img = new Image();
              img.src = url;
              await img.decode();
              const c = document.createElement('canvas');
              c.width = img.width; c.height = img.height;
              const g = c.getContext('2d');
              g.drawImage(img, 0, 0);
              const d = g.getImageData(0, 0, c.width, c.height).data;
              const counts = new Map();
              for (let i = 0; i < d.length; i += 4) {
                const k = (d[i] << 16) | (d[i + 1] << 8) | d[i + 2];
                counts.set(k, (counts.get(k) || 0) + 1);
              }
              const top = Math.max(...counts.values());
              const n = d.length / 4;
              return [(n - top) / n, counts.size];
            }""",
            url,
        )
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", type=pathlib.Path)
    ap.add_argument("--screenshots", type=pathlib.Path)
    args = ap.parse_args()
    if not args.report.is_file():
        print(f"error: {args.report}: no such file (run the bench first)", file=sys.stderr)
        return 2
    if not pathlib.Path(CHROMIUM).exists():
        print(f"error: {CHROMIUM} is missing (apt-get install chromium)", file=sys.stderr)
        return 2
    shots = args.screenshots
    if shots:
        shots.mkdir(parents=True, exist_ok=True)
    failures: list[str] = []

    def check(ok: bool, what: str) -> None:
        print(("ok    " if ok else "FAIL  ") + what)
        if not ok:
            failures.append(what)

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        requests: list[str] = []
        page.on("request", lambda r: requests.append(r.url))
        page.goto(args.report.resolve().as_uri())
        page.wait_for_selector("#drill-view svg#scene-svg")

        check(not errors, f"no console errors ({'; '.join(errors) or 'none'})")
        others = [u for u in requests if not u.startswith(("file:", "data:"))]
        check(not others, f"no network requests ({', '.join(others) or 'none'})")

        cells = page.locator("#headline table.heat td.cell").count()
        check(cells > 0, f"the headline heat map has cells ({cells})")
        headline = page.locator("#headline").screenshot()
        share, colours = ink(page, headline)
        check(share > MIN_INKED and colours >= MIN_COLOURS,
              f"the headline screenshot is not blank ({share:.1%} inked, {colours} colours)")

        scene = page.locator("#scene-svg")
        dias = page.locator("#scene-svg polyline.dia").count()
        ego = page.locator("#scene-svg circle.ego").count()
        check(dias > 0 and ego == 1, f"a drill-down frame is drawn ({dias} DIAs, {ego} ego)")
        frame_shot = page.locator("#drill-view").screenshot()
        share, colours = ink(page, frame_shot)
        check(share > MIN_INKED and colours >= MIN_COLOURS,
              f"the drill-down screenshot is not blank ({share:.1%} inked, {colours} colours)")
        if shots:
            (shots / "headline.png").write_bytes(headline)
            (shots / "drill-down.png").write_bytes(frame_shot)
            page.screenshot(path=str(shots / "page.png"), full_page=False)

        # The slider: the first frame draws differently from the judged one.
        before = scene.inner_html()
        time_before = page.locator("#drill-time").inner_text()
        page.locator("#drill-frame").evaluate(
            "s => { s.value = s.min; s.dispatchEvent(new Event('input')); }"
        )
        after = scene.inner_html()
        time_after = page.locator("#drill-time").inner_text()
        check(after != before and time_after != time_before,
              f"moving the frame slider redraws the scene ({time_before!r} -> {time_after!r})")

        # Another scene run (any family or regulation): the drawing changes.
        values = lambda sel: page.eval_on_selector_all(f"{sel} option", "os => os.map(o => o.value)")
        shown = page.locator("#drill-scene").input_value()
        runs = 0
        changed = False
        for family in values("#drill-family"):
            page.select_option("#drill-family", family)
            for regulation in values("#drill-regulation"):
                page.select_option("#drill-regulation", regulation)
                for value in values("#drill-scene"):
                    runs += 1
                    if value == shown:
                        continue
                    page.select_option("#drill-scene", value)
                    if page.locator("#scene-svg").count() and scene.inner_html() != after:
                        changed = True
                        break
                if changed:
                    break
            if changed:
                break
        check(changed, f"choosing another scene run redraws the drill-down ({runs} runs tried)")
        check(not errors, f"still no console errors after the interactions ({'; '.join(errors) or 'none'})")
        browser.close()
    if failures:
        print(f"{len(failures)} check(s) failed", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
