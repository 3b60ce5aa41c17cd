"""Unit conversions at the JSBSim boundary: JSBSim speaks feet, slugs, pounds and knots.

Every JSBSim property read or written by :mod:`bcbs_ros.sim` goes through these factors,
so SI values live on our side only.
"""
FT_M = 0.3048  #: metres per foot
LBF_N = 4.4482216152605  #: newtons per pound-force
SLUG_KG = 14.593902937206  #: kilograms per slug
SLUGFT3_KGM3 = SLUG_KG / FT_M**3  #: kg/m^3 per slug/ft^3
PSF_PA = LBF_N / FT_M**2  #: pascals per pound-force per square foot
FT2_M2 = FT_M**2  #: square metres per square foot
