"""Design a bridging controller for the reference system from scratch.

The question: the machine's cycle may take at most 1.45 s (the cycle without bridging
takes 1.32 s). Which bridging switch point saves the most compressed air within that, what
does it save, and how does it compare with a hand-written closed-loop controller?
"""

import sys
from pathlib import Path

import pneusim
from pneusim.optimise import optimise_switch
from pneusim.plots import plot_compare, plot_trade_off

out = Path(sys.argv[1] if len(sys.argv) > 1 else "design-out")
out.mkdir(parents=True, exist_ok=True)
system = pneusim.System()          # the reference system: 32 mm bore, 200 mm stroke
limit = 1.45                       # s, the longest cycle the machine allows

# 1. Search the switch point of the simplest rule: bridge until the piston has covered a
#    fraction of the stroke, then open the valve fully.
best = optimise_switch(limit, system, pneusim.Strategy("position"), max_runs=30)
b = best.best
print(f"best switch point: {b['switch']:.3f} of the stroke; cycle {b['cycle_time_s']:.3f} s,"
      f" saving {b['saving_percent']:.1f} % ({best.runs} runs)")
plot_trade_off(best.curve, out / "trade_off.png", limit=limit, best=b)

# 2. Check the design in one overlaid comparison with the plain cycle.
strategy = pneusim.Strategy("position", b["switch"])
plain, bridged, saving = pneusim.compare(system, strategy.scenario(system.cylinder.L))
plot_compare(plain, bridged, out / "compare.png")
print(f"compare: {saving['saving_percent']:.1f} % less supply air, "
      f"{saving['saving_nl']:.3f} NL per cycle")


# 3. The same idea as a sampled controller of one's own, at 1 kHz.
class SwitchAtPosition(pneusim.Controller):
    """Bridge until the piston passes x_switch (m), then open the valve fully."""

    sample_time = 1e-3

    def __init__(self, x_switch: float) -> None:
        self.x_switch = x_switch

    def update(self, m: pneusim.Measurement) -> pneusim.Command:  # noqa: D102
        if m.x < self.x_switch:
            return pneusim.Command(valve=0.0, bridge=True)
        return pneusim.Command(valve=1.0, bridge=False)


L = system.cylinder.L
x_switch = -L / 2 + b["switch"] * L
steps = list(pneusim.reference_task(False).steps)
steps[0] = pneusim.Step("extend", "extend", controller=SwitchAtPosition(x_switch),
                        until="x >= extended - 0.0005", timeout=5.0)
mine = pneusim.simulate(system, pneusim.Scenario("mine", tuple(steps)))
own = 100 * (1 - mine.summary["supply_air_kg"] / plain.summary["supply_air_kg"])
print(f"own controller: cycle {mine.summary['cycle_time_s']:.3f} s, saving {own:.1f} %")
