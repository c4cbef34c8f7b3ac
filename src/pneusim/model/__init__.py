"""The seed's model: its six submodels and their assembly into one hybrid system.

One module per submodel (:mod:`~pneusim.model.cylinder` eq. 1, the piston and load;
:mod:`~pneusim.model.friction` Fig. 3, stick-slip; :mod:`~pneusim.model.chambers` eq. 2;
:mod:`~pneusim.model.orifice` eq. 8-9; :mod:`~pneusim.model.control_valve` eq. 7 and
10-11, the 5/3 valve; :mod:`~pneusim.model.bridging_valve`, the 2/2 valve;
:mod:`~pneusim.model.tubes` eq. 3-6), then :mod:`~pneusim.model.layout` (the state
vector, discrete state, outputs and time-series columns), :mod:`~pneusim.model.constants`
(the numbers the equations read) and :mod:`~pneusim.model.assembly` (the right-hand side,
the tubes' waves, the switching functions and mode changes). Every equation is written once,
as a plain function marked ``jitable`` that both engines call.
"""
