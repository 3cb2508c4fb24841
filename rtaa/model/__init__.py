"""The vehicle model shared by monitor and fallback (numpy, CasADi)."""
