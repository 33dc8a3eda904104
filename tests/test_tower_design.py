"""The design numbers meet the paper's targets (Tables 3-4), and the closed-form beam reference is right."""

import math

import pytest

from rthm_mj.tower.build import build_tower
from rthm_mj.tower.design import Part, cantilever_tip_mass_f1_hz, combine, hollow_cylinder_inertia
from rthm_mj.tower.modal import tower_mass
from rthm_mj.tower.params import TARGET_COM_Z_M, TARGET_MASS_KG, LoadingParams, TowerParams


def test_beam_without_tip_mass_is_the_textbook_cantilever():
    # clamped-free beam (Blevins 1979, ch. 8): f1 = (1.87510407)^2 / (2 pi) sqrt(EI / (mu L^4))
    f = cantilever_tip_mass_f1_hz(2.0, 3.0, 1.5, 0.0)
    assert f == pytest.approx(1.87510407**2 / (2 * math.pi) * math.sqrt(2.0 / (3.0 * 1.5**4)), rel=1e-8)


def test_beam_with_heavy_tip_mass_tends_to_the_lumped_oscillator():
    # M >> mu L: k = 3 EI / L^3 with the beam's effective mass 33/140 mu L (Rayleigh); the remaining error is
    # O((mu L / M)^2), 1e-8 at mu L / M = 1e-4
    EI, mu, L, M = 80.0, 0.2, 0.86, 2000.0
    f_lumped = math.sqrt(3 * EI / L**3 / (M + 33 / 140 * mu * L)) / (2 * math.pi)
    assert cantilever_tip_mass_f1_hz(EI, mu, L, M) == pytest.approx(f_lumped, rel=1e-7)


def test_rotary_inertia_and_offset_lower_the_frequency():
    base = cantilever_tip_mass_f1_hz(80.0, 0.2, 0.86, 0.9)
    assert cantilever_tip_mass_f1_hz(80.0, 0.2, 0.86, 0.9, 6e-4) < base
    with_j = cantilever_tip_mass_f1_hz(80.0, 0.2, 0.86, 0.9, 6e-4)
    assert cantilever_tip_mass_f1_hz(80.0, 0.2, 0.86, 0.9, 6e-4, 0.027) < with_j


@pytest.mark.parametrize("bad", [dict(ei_Nm2=0.0), dict(mu_kg_per_m=-1.0), dict(tip_mass_kg=-1.0)])
def test_beam_bad_input(bad):
    args = dict(ei_Nm2=80.0, mu_kg_per_m=0.2, length_m=0.86, tip_mass_kg=0.9) | bad
    with pytest.raises(ValueError, match=next(iter(bad))):
        cantilever_tip_mass_f1_hz(**args)


def _parts(t: TowerParams):
    it_t, ia_t = hollow_cylinder_inertia(t.tube_mass_kg, t.tube_od_m / 2, t.tube_id_m / 2, t.tube_length_m)
    it_f, ia_f = hollow_cylinder_inertia(t.flange_mass_kg, t.flange_od_m / 2, t.tube_od_m / 2, t.flange_thickness_m)
    return [
        Part("tube", t.tube_mass_kg, t.base_z_m + t.tube_length_m / 2, it_t, ia_t),
        Part("flange", t.flange_mass_kg, t.base_z_m + t.flange_thickness_m / 2, it_f, ia_f),
        Part("block", t.block_mass_kg, t.block_centre_z_m, *t.block_inertia_kgm2),
    ]


def test_design_meets_mass_and_centre_of_mass_targets():
    t = TowerParams.design()
    mp = combine(_parts(t))
    # paper Table 3 design values with the +-1 % of the issue
    assert mp.mass_kg == pytest.approx(TARGET_MASS_KG, rel=0.01)
    assert mp.com_z_m == pytest.approx(TARGET_COM_Z_M, rel=0.01)
    # the chosen numbers are much closer than that (params.py says within 0.05 %)
    assert mp.mass_kg == pytest.approx(TARGET_MASS_KG, rel=5e-4)
    assert mp.com_z_m == pytest.approx(TARGET_COM_Z_M, rel=5e-4)


@pytest.mark.parametrize("segments", [5, 10, 20])
def test_compiled_model_mass_matches_the_design(segments):
    # the MuJoCo bodies carry the same mass and centre of mass as the hand sum; the only difference is the
    # 6-significant-digit XML the model is compiled from (relative 1e-6)
    t = TowerParams.design(segments=segments)
    mp = combine(_parts(t))
    for loading in (None, LoadingParams()):  # loading hardware is not part of the tower's total mass
        rep = tower_mass(build_tower(t, loading).model, segments)
        assert rep.mass_kg == pytest.approx(mp.mass_kg, rel=1e-5)
        assert rep.com_z_m == pytest.approx(mp.com_z_m, rel=1e-5)


def test_design_is_consistent_with_real_aluminium():
    # E I / h from the real tube gives, with gravity, an untuned f1 within 1.5 % of 3.15 Hz: tuning changes
    # the hinge stiffness by less than 3 % (the design is not rescued by the tuning)
    tu = build_tower(TowerParams.design()).tuning
    assert tu.f1_untuned_hz == pytest.approx(3.15, rel=0.015)
    assert tu.stiffness_factor == pytest.approx(1.0, abs=0.03)
