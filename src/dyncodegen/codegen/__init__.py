"""From the methods' CasADi functions to compiled C: the functions to emit (``model``), CasADi's
statements (``emit``), the simulator's choices and defaults (``simulator``), the jinja2 templates
(``render``) and the cached cffi build (``build``)."""
