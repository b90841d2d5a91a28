"""Sliders and buttons in Meshcat that change a problem and re-solve it live: the tutorials' loop, and
the short-run switch that lets the tests drive it.

    controls = Controls(meshcat)
    controls.slider("goal x [m]", 0.0, 20.0, 0.5, 12.0)
    controls.button("Solve")

    def update(values, events):          # values: {slider: value}; events: changed sliders, clicked buttons
        if "Solve" in events: ...

    controls.loop(update, script=[{"goal x [m]": 8.0}, {"Solve"}])

`Controls.loop` calls ``update`` once with the initial values (events = {"start"}), then whenever a
slider moves or a button is clicked, until the user clicks the loop's "Stop" button or presses Ctrl-C
(in Jupyter: interrupts the kernel). Then it removes its controls, so the next loop of the same page
starts clean.

The short-run switch: with the environment variable ``DGMC_TUTORIAL_SHORT=1`` (`short_run()`), a
tutorial computes a small version of each problem, and `Controls.loop` does not wait for a person: it
plays ``script`` instead, one step per entry. A step sets its sliders with `Meshcat.SetSliderValue` and
reads them back with `Meshcat.GetSliderValue` (so the values pass through Meshcat, clamped and rounded to
the slider's step as a browser would send them), and names the buttons it clicks. Drake's public API
cannot click a button, so a scripted click is handed to ``update`` as an event directly: the same call a
real click makes. The tests run every tutorial this way (`tests/test_tutorials.py`).
"""

import os
import sys
import tempfile
import time
from pathlib import Path

SHORT_ENV = "DGMC_TUTORIAL_SHORT"
PLOTS_ENV = "DGMC_TUTORIAL_PLOTS"
START = "start"
"""The event of `Controls.loop`'s first call of ``update``."""


def short_run():
    """True when ``DGMC_TUTORIAL_SHORT`` is set to anything but "" or "0": run a tiny version and exit."""
    return os.environ.get(SHORT_ENV, "") not in ("", "0")


def plots_dir(create=True):
    """Where tutorials write their PNG plots: ``$DGMC_TUTORIAL_PLOTS``, else ``dgmc_tutorials`` in the
    system's temporary folder (created if missing, unless ``create`` is false); a `ValueError` naming
    the variable when that path is not a folder or cannot be created."""
    folder = Path(os.environ.get(PLOTS_ENV) or Path(tempfile.gettempdir()) / "dgmc_tutorials")
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{PLOTS_ENV}={str(folder)[:80]!r}: that path is not a folder")
    if create:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise ValueError(
                f"{PLOTS_ENV}={str(folder)[:80]!r}: cannot create that folder "
                f"({error.strerror or type(error).__name__})"
            ) from None
    return folder


class Controls:
    """The sliders and buttons of one interactive loop on a Meshcat page (module docstring).

    Args:
        meshcat: a `pydrake.geometry.Meshcat`.
        short: play scripts instead of waiting for a person (default `short_run()`).
        stop: the label of the button that ends the loop.
    """

    def __init__(self, meshcat, short=None, stop="Stop"):
        self.meshcat = meshcat
        self.short = short_run() if short is None else bool(short)
        self.stop = str(stop)
        self.sliders = {}
        self.buttons = []

    def slider(self, name, lower, upper, step, value):
        """Adds a slider; returns its value after Meshcat's rounding to ``step`` and clamping."""
        if not (lower < upper and step > 0):
            raise ValueError(f"slider {name!r}: needs lower < upper and step > 0, got ({lower}, {upper}, step {step})")
        if name in self.sliders or name in self.buttons or name == self.stop:
            raise ValueError(f"slider {name!r}: a control of that name already exists")
        actual = self.meshcat.AddSlider(name, float(lower), float(upper), float(step), float(value))
        self.sliders[name] = actual
        return actual

    def button(self, name):
        """Adds a button (clicks are counted from now)."""
        if name in self.sliders or name in self.buttons or name == self.stop:
            raise ValueError(f"button {name!r}: a control of that name already exists")
        self.meshcat.AddButton(name)
        self.buttons.append(name)

    def values(self):
        """{slider name: its current value in Meshcat}."""
        return {name: self.meshcat.GetSliderValue(name) for name in self.sliders}

    def set(self, name, value):
        """Moves a slider from Python (as a script does); returns the value Meshcat kept."""
        if name not in self.sliders:
            raise ValueError(f"no slider named {name!r}; sliders: {sorted(self.sliders)}")
        return self.meshcat.SetSliderValue(name, float(value))

    def loop(self, update, script=(), poll_s=0.05):
        """Runs ``update(values, events)`` at the start and after every change until "Stop" or Ctrl-C
        (or, in the short run, once per ``script`` step after the start); returns how many times it ran.

        ``script``: a list of steps, each a dict {slider: value}, a set/list of button names, or a dict
        with both (button names as keys with the value None)."""
        self.meshcat.AddButton(self.stop)
        calls = 0
        try:
            values = self.values()  # before the first call: what changes during it is an event afterwards
            clicks = {name: self.meshcat.GetButtonClicks(name) for name in self.buttons}
            if not self.short:
                print(
                    f"  Meshcat: {self.meshcat.web_url()}: move the sliders, click the buttons; "
                    f"click '{self.stop}' (or press Ctrl-C) to go on.",
                    flush=True,
                )
            update(values, {START})
            calls += 1
            if self.short:
                for step in script:
                    events = self._play(step)
                    if events:  # as in a person's session: no change, no call
                        update(self.values(), events)
                        calls += 1
                print(
                    f"  short run: the interactive loop ran {calls} times (the start, then {len(script)} scripted "
                    f"{'step' if len(script) == 1 else 'steps'})"
                )
                return calls
            while self.meshcat.GetButtonClicks(self.stop) == 0:
                time.sleep(poll_s)
                now = self.values()
                events = {name for name, value in now.items() if value != values[name]}
                for name in self.buttons:
                    count = self.meshcat.GetButtonClicks(name)
                    if count != clicks[name]:
                        events.add(name)
                        clicks[name] = count
                if events:
                    values = now
                    update(now, events)
                    calls += 1
        except KeyboardInterrupt:
            print("  stopped (Ctrl-C)", file=sys.stderr)
        finally:
            self.meshcat.DeleteAddedControls()
            self.sliders, self.buttons = {}, []
        return calls

    def _play(self, step):
        events = set()
        items = step.items() if isinstance(step, dict) else ((name, None) for name in step)
        for name, value in items:
            if value is None:
                if name not in self.buttons:
                    raise ValueError(f"script clicks {name!r}, which is not a button; buttons: {self.buttons}")
                events.add(name)
            else:
                before = self.meshcat.GetSliderValue(name) if name in self.sliders else None
                if self.set(name, value) != before:
                    events.add(name)
        return events
