"""Exercise intensity in METs and energy in kcal from measured jumps (formulas and sources in
docs/analytics.md)."""

from __future__ import annotations

G_M_S2 = 9.80665  # standard gravity

# 1 MET = 1 kcal per kg per hour = 4184 J / 3600 s per kg.
WATTS_PER_KG_PER_MET = 4184.0 / 3600.0
JOULES_PER_KCAL = 4184.0

# Lower bounds in MET of each zone (Norton, Norton & Sadgrove 2010, J Sci Med Sport 13:496-502).
ZONES = (("sedentary", 0.0), ("light", 1.6), ("moderate", 3.0), ("vigorous", 6.0), ("high", 9.0))


def jump_work_j_per_kg(jump_height_mm: float, muscle_efficiency: float) -> float:
    """Metabolic energy of one jump per kg of body mass: the positive work of lifting the centre
    of mass by the jump height (g h) divided by the efficiency of positive muscular work."""
    return G_M_S2 * max(0.0, jump_height_mm) / 1000.0 / muscle_efficiency


def jump_met(jump_height_mm: float, cycle_s: float, muscle_efficiency: float, rest_met: float) -> float:
    """Intensity of one jump: the session's MET formula over that jump's own cycle, i.e. its
    energy (``jump_work_j_per_kg``) spent at its rate, one jump per ``cycle_s`` (the launching
    contact plus the flight, touchdown to touchdown)."""
    return met(jump_work_j_per_kg(jump_height_mm, muscle_efficiency), cycle_s, rest_met)


def met(work_j_per_kg: float, seconds: float, rest_met: float) -> float:
    """Mean MET over ``seconds`` during which ``work_j_per_kg`` of jump energy was spent."""
    if seconds <= 0:
        return rest_met
    return rest_met + work_j_per_kg / seconds / WATTS_PER_KG_PER_MET


def zone(met_value: float) -> str:
    """Name of the intensity zone of a MET value."""
    name = ZONES[0][0]
    for zone_name, lower in ZONES:
        if met_value >= lower:
            name = zone_name
    return name


def kcal(weight_kg: float, duration_s: float, work_j_per_kg: float, rest_met: float) -> float:
    """Energy over a session: standing cost for the whole duration plus the jumps' energy."""
    return weight_kg * (rest_met * max(0.0, duration_s) / 3600.0 + work_j_per_kg / JOULES_PER_KCAL)
