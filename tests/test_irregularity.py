"""Rail profiles: PSD levels and conventions, the spectral representation, reproducibility,
tabulation, measured profiles, and wheels running over them."""

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import SCENARIOS, model_of, scenario_table

from tikwrc.cli import main
from tikwrc.config.model import build
from tikwrc.config.scenario import ScenarioError, load_scenario, scenario_from_dict
from tikwrc.models.irregularity import (
    PSD_MODELS,
    GridProfile,
    ProfileError,
    SineProfile,
    band_variance,
    draw_psd_profile,
    measured_profile,
    psd_from_csv,
    psd_model,
    random_profile,
    sample_phases,
    spectral_lines,
    tabulate,
)
from tikwrc.output.runner import run
from tikwrc.solve.direct import simulate_direct
from tikwrc.solve.driver import simulate

BAND = (1.0, 120.0)
OMEGA_BAND = (2 * np.pi / BAND[1], 2 * np.pi / BAND[0])


@pytest.mark.parametrize("name", sorted(PSD_MODELS))
def test_ensemble_variance_matches_the_psd_integral(name):
    """Variance over 1000 samples at 20 points 150 m apart (20,000 nearly independent values:
    the estimator's relative standard deviation is √(2/20000) = 1 %; 3 % is three of them)."""
    psd = PSD_MODELS[name]
    omega, amplitude = spectral_lines(psd, *BAND, terms=500)
    x = 150.0 * np.arange(20)
    phases = np.stack([sample_phases(11, k, len(omega)) for k in range(1000)])
    values = np.sin(x[None, :, None] * omega + phases[:, None, :]) @ amplitude
    target = band_variance(psd, *OMEGA_BAND)
    assert np.mean(values**2) == pytest.approx(target, rel=0.03)
    # the lines carry the band's variance exactly (bin integrals, not a midpoint rule)
    assert 0.5 * np.sum(amplitude**2) == pytest.approx(target, rel=1e-12)


def test_bin_integrals_avoid_the_midpoint_trap():
    """A uniform midpoint rule with 256 terms underestimates the steep FRA spectrum's variance
    (measured: 1.9 % low over 1–120 m); the log-spaced bin integrals are exact at any count
    (checked against the closed form)."""
    psd = psd_model("fra-4")
    lo, hi = OMEGA_BAND
    exact = 1e-4 * psd.k * psd.a_v * ((1 / lo - 1 / hi) - (np.arctan(hi / psd.omega_c) - np.arctan(lo / psd.omega_c))
                                      / psd.omega_c)
    d_omega = (hi - lo) / 256
    midpoint = np.sum(psd(lo + d_omega * (np.arange(256) + 0.5))) * d_omega
    assert midpoint < 0.99 * exact
    for terms in (16, 256, 2000):
        _, amplitude = spectral_lines(psd, *BAND, terms=terms)
        assert 0.5 * np.sum(amplitude**2) == pytest.approx(exact, rel=1e-10)


def test_welch_estimate_follows_the_target():
    draw = draw_psd_profile(psd_model("german-low"), 20000.0, 0.25, *BAND, terms=2000, seed=3)
    omega, s = draw.welch(400.0)
    inside = (omega > 1.5 * OMEGA_BAND[0]) & (omega < OMEGA_BAND[1] / 1.1)
    ratio = s[inside] / draw.target_psd(omega[inside])
    # 400 m Hann segments, ~100 averaged: each estimate scatters by ~10 %; averaged over 39
    # log-spaced bands the scatter is a few %. Measured: 0.89–1.27 raw, 0.94–1.10 in bands.
    assert 0.8 < ratio.min() and ratio.max() < 1.4
    bands = np.digitize(omega[inside], np.geomspace(omega[inside][0], omega[inside][-1], 40))
    band_means = np.array([ratio[bands == k].mean() for k in np.unique(bands)])
    assert np.all(np.abs(band_means - 1.0) < 0.15)
    assert draw.std == pytest.approx(draw.target_std, rel=0.03)


def test_iso_8608_level_against_its_published_angular_ordinate():
    """ISO 8608:1995 Table 1 publishes each class twice: G_d(n0) at n0 = 0.1 cycle/m and Φ(Ω0) at
    Ω0 = 1 rad/m (class A: 16 and 1, doubling per class by 4: B 64/4 … H 262144/16384, 1e-6 m³).
    The models are defined from the first; the conversion to rad/m must give the second (the
    table rounds Φ(Ω0): 16/(2π) (2π·0.1)² = 1.005)."""
    published = {"a": 1, "b": 4, "c": 16, "d": 64, "e": 256, "f": 1024, "g": 4096, "h": 16384}
    for cls, phi0 in published.items():
        assert psd_model(f"iso-{cls}")(np.array([1.0]))[0] == pytest.approx(phi0 * 1e-6, rel=0.01)


def test_fra_level_is_the_k_form_not_the_2pi_form():
    """The FRA spectrum with k = 0.25 and A_v in cm²·rad/m (Hamid & Yang); the 2π A_v form that
    some codes use with the same table is 8π times higher."""
    psd = psd_model("fra-6")
    omega = np.array([0.1, 1.0, 5.0])
    two_pi_form = 2 * np.pi * 0.0339e-4 * 0.8245**2 / (omega**2 * (omega**2 + 0.8245**2))
    np.testing.assert_allclose(two_pi_form / psd(omega), 8 * np.pi, rtol=1e-12)


def test_same_seed_and_sample_is_bit_identical_and_independent_of_other_draws():
    psd = psd_model("fra-5")
    a = random_profile(psd, seed=7, sample=3)
    b = random_profile(psd, seed=7, sample=3)
    np.testing.assert_array_equal(a.phases, b.phases)
    x = np.linspace(0, 500, 101)
    assert np.array_equal(a(x), b(x))
    assert not np.array_equal(random_profile(psd, seed=7, sample=4)(x), a(x))
    assert not np.array_equal(random_profile(psd, seed=8, sample=3)(x), a(x))
    # sample k does not depend on how many samples are drawn, nor in which order
    batch = [sample_phases(7, k, 2000) for k in (5, 4, 3)]
    np.testing.assert_array_equal(batch[2], a.phases)


def test_tabulated_sines_match_the_sines():
    profile = random_profile(psd_model("german-high"), seed=2)
    grid = tabulate(profile, -50.0, 150.0)
    x = np.random.default_rng(0).uniform(-50.0, 150.0, 2000)
    # cubic Hermite with exact slopes at λ_min/24: error ≤ (2π/24)⁴/384 of each 1 m term
    assert np.max(np.abs(grid(x) - profile(x))) < 2e-5 * np.abs(profile(x)).max()


def test_a_profile_on_a_grid_is_the_sum_of_its_terms():
    """SineProfile.on_grid (the table the kernels read, two matrix products per quantity over
    all its blocks) against the 2,000 terms summed at each point (SineProfile.__call__ and
    .slope): 1e-13 of the peak (measured 1.5e-14 on 12,000 points; the direct sum's own
    arguments k x carry ~1e-14), across block edges and for a last block cut short."""
    profile = random_profile(psd_model("fra-4"), seed=2, sample=3)
    x0, dx, n = -50.0, 1.0 / 24.0, 12_001
    f, df = profile.on_grid(x0, dx, n)
    x = x0 + dx * np.arange(n)
    assert len(f) == len(df) == n
    assert np.max(np.abs(f - profile(x))) <= 1e-13 * np.max(np.abs(f))
    assert np.max(np.abs(df - profile.slope(x))) <= 1e-13 * np.max(np.abs(df))


def test_profiles_drawn_side_by_side_are_those_drawn_one_after_another():
    """A Monte Carlo batch draws its samples' profiles on threads (tikwrc.base.threads.side_by_side):
    each is the same to the bit as drawn alone, in the samples' order, and the BLAS pin is
    whole afterwards (one thread inside a block, the library's own count after it)."""
    from threadpoolctl import threadpool_info

    from tikwrc.base import threads

    def draw(sample):
        return random_profile(psd_model("fra-4"), seed=5, sample=sample).on_grid(-50.0, 1.0 / 24.0, 6_001)

    before = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    alone = [draw(k) for k in (3, 1, 2, 0)]
    together = threads.side_by_side(draw, (3, 1, 2, 0), threads=2)
    for (f, df), (g, dg) in zip(alone, together):
        assert np.array_equal(f, g) and np.array_equal(df, dg)
    assert threads._depth[0] == 0
    assert [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"] == before
    with threads.one_blas_thread():
        inside = threads.side_by_side(lambda _: [lib["num_threads"] for lib in threadpool_info()
                                                 if lib["user_api"] == "blas"], range(3), threads=2)
    assert all(counts == [1] * len(before) for counts in inside)


def test_measured_profile_from_csv(tmp_path):
    x = np.arange(0.0, 100.01, 0.25)
    f = 0.002 * np.sin(2 * np.pi * x / 8.0)
    path = tmp_path / "measured.csv"
    np.savetxt(path, np.column_stack([x, f]), delimiter=",", header="x,f", comments="")
    profile = measured_profile(path)
    xx = np.linspace(1.0, 99.0, 777)
    # a cubic spline through 32 points per wavelength: relative error ~ (2π/32)⁴/384
    assert np.max(np.abs(profile(xx) - 0.002 * np.sin(2 * np.pi * xx / 8.0))) < 1e-5 * 0.002
    assert profile.covers(0.0, 100.0) and not profile.covers(-1.0, 50.0)
    bad = tmp_path / "bad.csv"
    bad.write_text("position,height\n0,0\n1,0\n")
    with pytest.raises(ProfileError, match="needs columns x, f"):
        measured_profile(bad)


def test_psd_table_interpolates_log_log_in_either_unit(tmp_path):
    omega = np.geomspace(0.01, 100.0, 12)
    s = 3e-7 * omega**-3.0
    rad = tmp_path / "rad.csv"
    np.savetxt(rad, np.column_stack([omega, s]), delimiter=",",
               header="wavenumber_rad_per_m,psd_m2_per_rad_per_m", comments="")
    cyc = tmp_path / "cyc.csv"
    np.savetxt(cyc, np.column_stack([omega / (2 * np.pi), s * 2 * np.pi]), delimiter=",",
               header="frequency_cycles_per_m,psd_m2_per_cycle_per_m", comments="")
    probe = np.array([0.05, 1.3, 40.0])
    for path in (rad, cyc):
        # a power law is a straight line in log-log: interpolation is exact
        np.testing.assert_allclose(psd_from_csv(path)(probe), 3e-7 * probe**-3.0, rtol=1e-10)
    with pytest.raises(ProfileError, match="covers"):
        psd_from_csv(rad)(np.array([200.0]))


def test_wheel_follows_a_long_sine_quasi_statically():
    """A wheel at 2 m/s over a 40 m sine on the rigid rail: excitation at 0.05 Hz against its
    2.6 Hz bounce, so it rides on the profile with the static compression, 1/(1-r²) - 1 = 4e-4."""
    sine = dict(kind="sines", amplitudes=[0.005], wavelengths=[40.0], phases=[0.0])
    model = model_of(scenario_table([dict(type="sprung_mass", position=-60.0, mass=5750.0, contact_stiffness=1.595e6)],
                                    speed=2.0, dt=0.01, duration=31.0, irregularity=sine,
                                    track=dict(approach=60.0, exit=30.0)))
    h = run(model).history
    x = -60.0 + 2.0 * h.t
    rigid = x < 0.0
    expected = 0.005 * np.sin(2 * np.pi * x / 40.0) - 5750.0 * 9.81 / 1.595e6
    assert np.max(np.abs(h.wheel_displacement[rigid, 0] - expected[rigid])) < 0.01 * 0.005


def test_wheel_on_a_short_steep_sine_separates_and_lands_again():
    sine = dict(kind="sines", amplitudes=[0.002], wavelengths=[1.0], phases=[0.0])
    result = run(model_of(scenario_table([dict(type="sprung_mass", position=-20.0, mass=1500.0,
                                               contact_stiffness=1.4e9)], speed=30.0, dt=2e-4, duration=0.8,
                                         irregularity=sine)))
    force = result.history.wheel_force[:, 0]
    # the rail accelerates at a (2π c/λ)² = 71 m/s² ≫ g: the wheel cannot follow it
    assert result.summary["separated"] and result.summary["first_separation_time"] < 20.0 / 30.0
    first_loss = np.flatnonzero(force == 0.0)[0]
    assert np.any(force[first_loss:] > 0.0)  # contact regained after separating
    assert result.summary["contact_force_min"] == 0.0


def test_psd_profile_runs_identically_with_pcg_and_direct():
    model = build(load_scenario(SCENARIOS / "fra_sprung_mass.toml", ["solver.duration=0.9"]))
    assert isinstance(model.system.profile, GridProfile)  # 2000 lines, tabulated for both solvers
    cg = simulate(model.system, model.settings, model.probes)[0]
    direct = simulate_direct(model.system, model.settings, model.probes)
    for a, b in ((cg.displacement, direct.displacement), (cg.wheel_force, direct.wheel_force)):
        assert np.max(np.abs(a - b)) <= 1e-8 * np.abs(b).max()


def test_irregular_rail_of_paper_4_2_runs_from_its_scenario():
    summary = run(build(load_scenario(SCENARIOS / "two_mass_irregular.toml"))).summary
    smooth = run(build(load_scenario(SCENARIOS / "two_mass.toml", ["solver.dt=0.0005"]))).summary
    # the hard Hertzian spring (81 Hz with the wheel) makes the 5757.5 kg wheel follow the 2.5 m
    # sine at 47.78 m/s (ω = 120 rad/s, 0.55 mm): its inertia alone swings the contact force by
    # 2 m_w ω² a = 92 kN beyond the smooth rail's swing (measured 142 kN: the sine's 19.1 Hz
    # also excites the bridge's second mode, f2 = 4 f1)
    omega = 2 * np.pi * 47.78 / 2.5
    inertia_swing = 2 * 5757.5 * omega**2 * 5.523e-4
    irregular_swing = summary["contact_force_max"] - summary["contact_force_min"]
    smooth_swing = smooth["contact_force_max"] - smooth["contact_force_min"]
    assert irregular_swing - smooth_swing > inertia_swing


def test_set_seed_changes_the_profile():
    base = build(load_scenario(SCENARIOS / "fra_sprung_mass.toml"))
    other = build(load_scenario(SCENARIOS / "fra_sprung_mass.toml", ["irregularity.seed=7"]))
    x = np.linspace(-20, 40, 50)
    assert not np.allclose(base.system.profile(x), other.system.profile(x))
    assert other.scenario.irregularity.seed == 7


@pytest.mark.parametrize("irregularity, key, words", [
    (dict(kind="psd", psd="fra-9"), "irregularity.psd", "not one of"),
    (dict(kind="psd", psd="fra-4", psd_file="x.csv"), "irregularity.psd", "give one of"),
    (dict(kind="psd", psd="fra-4", wavelength_min=50.0, wavelength_max=20.0), "irregularity.wavelength_min",
     "must be below"),
    (dict(kind="psd", psd="fra-4", terms=0), "irregularity.terms", "expected an integer >= 1"),
    (dict(kind="file", path="missing.csv"), "irregularity.path", "no such file"),
    (dict(kind="sines", amplitudes=[0.001, 0.002], wavelengths=[3.0]), "irregularity.wavelengths", "expected 2"),
    (dict(kind="sines", amplitudes=[0.001], wavelengths=[3.0], seed=3), "irregularity.seed", "unknown key"),
])
def test_bad_irregularity_keys(irregularity, key, words):
    table = scenario_table([dict(type="sprung_mass", position=0.0, mass=5750.0, contact_stiffness=1.595e6)],
                           irregularity=irregularity)
    with pytest.raises(ScenarioError) as err:
        build(scenario_from_dict(table))
    assert f": {key}: " in str(err.value) and words in str(err.value)


def test_measured_profile_must_cover_the_wheels_travel(tmp_path):
    x = np.arange(-10.0, 20.0, 0.5)
    np.savetxt(tmp_path / "short.csv", np.column_stack([x, 0 * x]), delimiter=",", header="x,f", comments="")
    text = (SCENARIOS / "sprung_mass.toml").read_text() + '\n[irregularity]\nkind = "file"\npath = "short.csv"\n'
    (tmp_path / "case.toml").write_text(text)
    with pytest.raises(ScenarioError, match=r"irregularity.path: the profile covers x = -10 … 19.5 m, but the wheels"):
        build(load_scenario(tmp_path / "case.toml"))


def test_irregularity_command(tmp_path):
    result = CliRunner().invoke(main, ["irregularity", "--psd", "fra-4", "--length", "2000", "--dx", "0.25",
                                       "--seed", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    data = np.loadtxt(tmp_path / "profile.csv", delimiter=",", skiprows=1)
    assert data.shape == (8001, 2) and data[-1, 0] == 2000.0
    target = np.sqrt(band_variance(psd_model("fra-4"), *OMEGA_BAND))
    assert f"target {1e3 * target:.4f} mm" in result.output
    assert f"standard deviation {1e3 * np.std(data[:, 1]):.4f} mm" in result.output
    for png in ("profile.png", "profile_psd.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
    listing = CliRunner().invoke(main, ["irregularity", "--list"])
    assert all(name in listing.output for name in PSD_MODELS)
    from_scenario = CliRunner().invoke(main, ["irregularity", "--scenario", str(SCENARIOS / "fra_sprung_mass.toml"),
                                              "--out", str(tmp_path / "s")])
    assert from_scenario.exit_code == 0, from_scenario.output
    assert "(psd)" in from_scenario.output and "target" in from_scenario.output
    drawn = np.loadtxt(tmp_path / "s" / "profile.csv", delimiter=",", skiprows=1)
    model = build(load_scenario(SCENARIOS / "fra_sprung_mass.toml"))
    np.testing.assert_allclose(drawn[:, 1], model.system.profile(drawn[:, 0]), rtol=1e-9)  # 10 digits written


def test_sine_profile_standard_deviation():
    profile = SineProfile(np.array([0.003, 0.004]), np.array([2.0, 7.0]), np.zeros(2))
    x = np.linspace(0.0, 14000.0, 1_400_001)
    assert profile.standard_deviation == pytest.approx(np.std(profile(x)), rel=1e-4)
