"""The 1:90 physical tower in MuJoCo: parameters (``params``), element names (``names``), design formulas
(``design``), MJCF assembly (``mjcf``), tuning (``tune``), modal analysis (``modal``), model building
(``build``) and the loading system's delay (``loading``). Model scale, SI units."""
