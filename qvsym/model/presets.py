"""Preset models (docs/design.md sections 1-2). Each preset is a function returning a Model;
its docstring gives the equation, the meaning and units of every parameter, and where the
default values come from. ``PRESETS`` maps the preset names to these functions. Tests use
them as shared fixtures.
"""

from __future__ import annotations

from qvsym.model.core import Model

__all__ = ["PRESETS", "quarter_vehicle", "duffing", "quarter_car_2dof", "quarter_car_2dof_exciter",
           "half_car_4dof", "GRAVITY"]


def quarter_vehicle() -> Model:
    """Quarter vehicle on a double-eccentric-shaft exciter (the seed paper, reconstructed).

    Equation (x: combined tire + suspension deflection, m)::

        m x'' + c1 x' + c2 x'^2 + k1 x + k2 x^2 + k3 x^3 = me w^2 cos(w t)

    ==== ======= ========== ==================================================================
    name default unit       meaning / source
    ==== ======= ========== ==================================================================
    m    365     kg         quarter of a 1460 kg car
    c1   250     N s/m      linear damping, damping ratio ~0.05 (the paper varies it)
    c2   300     N s^2/m^2  quadratic (asymmetric) shock-absorber damping
    k1   17.9e3  N/m        19.96 kN/m suspension in series with 175.5 kN/m tire; w_n ~ 7 rad/s
    k2   1.8e5   N/m^2      quadratic stiffness: asymmetry, DC offset, even harmonics
    k3   7.2e6   N/m^3      cubic hardening; stiffness doubles at about 5 cm
    me   5.5     kg m       exciter unbalance 2 m0 e (the paper varies it); force me w^2
    ==== ======= ========== ==================================================================

    The paper's model section is lost; this is the reconstruction of docs/design.md section 1
    (polynomial spring and damper forces as in Sheng & Wu 2011).
    """
    return Model(
        name="quarter-vehicle",
        coordinates=("x",),
        parameters=(("m", 365.0), ("c1", 250.0), ("c2", 300.0), ("k1", 17.9e3),
                    ("k2", 1.8e5), ("k3", 7.2e6), ("me", 5.5)),
        kinetic="m*x_dot**2/2",
        potential="k1*x**2/2 + k2*x**3/3 + k3*x**4/4",
        dissipation="c1*x_dot**2/2 + c2*x_dot**3/3",
        forces=(("x", "me*w**2*cos(w*t)"),),
        description=quarter_vehicle.__doc__.strip().splitlines()[0],
        units=(("m", "kg"), ("c1", "N s/m"), ("c2", "N s^2/m^2"), ("k1", "N/m"),
               ("k2", "N/m^2"), ("k3", "N/m^3"), ("me", "kg m")),
    )


def duffing() -> Model:
    """Forced Duffing oscillator::

        m x'' + c x' + k x + k3 x^3 = F cos(w t)

    Parameters m (kg, default 1), c (N s/m, 0.3), k (N/m, 1), k3 (N/m^3, 1), F (N, 1).
    The defaults are the pyHarm tutorial Tuto_001 case (docs/references.md), a standard HB
    benchmark. k < 0 gives the twin-well oscillator (k = -1, c = 0.2, k3 = 1, F = 0.3 is
    the chaotic reference case of docs/references.md).
    """
    return Model(
        name="duffing",
        coordinates=("x",),
        parameters=(("m", 1.0), ("c", 0.3), ("k", 1.0), ("k3", 1.0), ("F", 1.0)),
        kinetic="m*x_dot**2/2",
        potential="k*x**2/2 + k3*x**4/4",
        dissipation="c*x_dot**2/2",
        forces=(("x", "F*cos(w*t)"),),
        description="Forced Duffing oscillator m x'' + c x' + k x + k3 x^3 = F cos(w t)",
        units=(("m", "kg"), ("c", "N s/m"), ("k", "N/m"), ("k3", "N/m^3"), ("F", "N")),
    )


#: standard gravity (m/s^2), for the static wheel loads of the tire-load outputs
GRAVITY = 9.81


def quarter_car_2dof() -> Model:
    """Two-DOF quarter car driven by the road, with a nonlinear suspension.

    zs: body (sprung mass) displacement, zu: wheel (unsprung mass) displacement, m; y(t): the
    road under the tire (a prescribed input), m; s = zs - zu is the suspension deflection,
    s' its rate::

        ms zs'' + cs s' + cs2 s'^2 + ks s + ks2 s^2 + ks3 s^3 = 0
        mu zu'' - cs s' - cs2 s'^2 - ks s - ks2 s^2 - ks3 s^3 + ct (zu' - y') + kt (zu - y) = 0
        y = Y cos(w t)

    The tire acts where the road moves it: V holds kt (zu - y)^2 / 2 and D holds
    ct (zu' - y')^2 / 2. Outputs: ``travel`` = zs - zu (m, the suspension working space),
    ``tire_force`` = kt (y - zu) + ct (y' - zu') (N, the dynamic tire load, positive in
    compression), ``tire_load_ratio`` = tire_force / ((ms + mu) g) (the dynamic tire load
    over the static wheel load, g = 9.81 m/s^2; its RMS is the road-holding measure) and
    ``body_acc`` = zs'' (m/s^2, for ride comfort).

    ===== ======= ========= =============================================================
    name  default unit      meaning / source
    ===== ======= ========= =============================================================
    ms    365     kg        quarter of a 1460 kg car (as quarter-vehicle)
    mu    40      kg        wheel, hub and brake
    ks    19.96e3 N/m       suspension spring (docs/design.md section 1)
    ks2   1.8e5   N/m^2     quadratic suspension stiffness
    ks3   7.2e6   N/m^3     cubic hardening of the suspension
    cs    600     N s/m     linear shock-absorber damping
    cs2   300     N s^2/m^2 quadratic shock-absorber damping
    kt    175.5e3 N/m       tire stiffness (docs/design.md section 1)
    ct    50      N s/m     tire damping
    Y     0.01    m         road amplitude (a 2 cm peak-to-peak sinusoidal road)
    ===== ======= ========= =============================================================

    The exciter-driven variant of the seed paper's platform is ``quarter-car-2dof-exciter``.
    """
    return Model(
        name="quarter-car-2dof",
        coordinates=("zs", "zu"),
        parameters=(("ms", 365.0), ("mu", 40.0), ("ks", 19.96e3), ("ks2", 1.8e5),
                    ("ks3", 7.2e6), ("cs", 600.0), ("cs2", 300.0), ("kt", 175.5e3),
                    ("ct", 50.0), ("Y", 0.01)),
        kinetic="ms*zs_dot**2/2 + mu*zu_dot**2/2",
        potential="ks*(zs - zu)**2/2 + ks2*(zs - zu)**3/3 + ks3*(zs - zu)**4/4 + kt*(zu - y)**2/2",
        dissipation="cs*(zs_dot - zu_dot)**2/2 + cs2*(zs_dot - zu_dot)**3/3 + ct*(zu_dot - y_dot)**2/2",
        description="Two-DOF quarter car driven by the road, nonlinear suspension spring and damper",
        units=(("ms", "kg"), ("mu", "kg"), ("ks", "N/m"), ("ks2", "N/m^2"), ("ks3", "N/m^3"),
               ("cs", "N s/m"), ("cs2", "N s^2/m^2"), ("kt", "N/m"), ("ct", "N s/m"), ("Y", "m"),
               ("y", "m"), ("travel", "m"), ("tire_force", "N"), ("tire_load_ratio", "1"),
               ("body_acc", "m/s^2")),
        inputs=(("y", "Y*cos(w*t)"),),
        outputs=(("travel", "zs - zu"),
                 ("tire_force", "kt*(y - zu) + ct*(y_dot - zu_dot)"),
                 ("tire_load_ratio", f"(kt*(y - zu) + ct*(y_dot - zu_dot))/((ms + mu)*{GRAVITY})"),
                 ("body_acc", "zs_ddot")),
    )


def quarter_car_2dof_exciter() -> Model:
    """Two-DOF quarter car with a nonlinear suspension, the exciter on the body (the seed
    paper's platform set-up with a wheel mass; the Neimark-Sacker example of the report).

    zs: body (sprung mass) displacement, zu: wheel (unsprung mass) displacement, m;
    s = zs - zu is the suspension deflection, s' its rate::

        ms zs'' + cs s' + cs2 s'^2 + ks s + ks2 s^2 + ks3 s^3 = me w^2 cos(w t)
        mu zu'' - cs s' - cs2 s'^2 - ks s - ks2 s^2 - ks3 s^3 + ct zu' + kt zu = 0

    ===== ======= ========= =============================================================
    name  default unit      meaning / source
    ===== ======= ========= =============================================================
    ms    365     kg        quarter of a 1460 kg car (as quarter-vehicle)
    mu    40      kg        wheel, hub and brake
    ks    19.96e3 N/m       suspension spring (docs/design.md section 1)
    ks2   1.8e5   N/m^2     quadratic suspension stiffness
    ks3   7.2e6   N/m^3     cubic hardening of the suspension
    cs    600     N s/m     linear shock-absorber damping
    cs2   300     N s^2/m^2 quadratic shock-absorber damping
    kt    175.5e3 N/m       tire stiffness (docs/design.md section 1)
    ct    50      N s/m     tire damping
    me    5.5     kg m      exciter unbalance (as quarter-vehicle)
    ===== ======= ========= =============================================================
    """
    return Model(
        name="quarter-car-2dof-exciter",
        coordinates=("zs", "zu"),
        parameters=(("ms", 365.0), ("mu", 40.0), ("ks", 19.96e3), ("ks2", 1.8e5),
                    ("ks3", 7.2e6), ("cs", 600.0), ("cs2", 300.0), ("kt", 175.5e3),
                    ("ct", 50.0), ("me", 5.5)),
        kinetic="ms*zs_dot**2/2 + mu*zu_dot**2/2",
        potential="ks*(zs - zu)**2/2 + ks2*(zs - zu)**3/3 + ks3*(zs - zu)**4/4 + kt*zu**2/2",
        dissipation="cs*(zs_dot - zu_dot)**2/2 + cs2*(zs_dot - zu_dot)**3/3 + ct*zu_dot**2/2",
        forces=(("zs", "me*w**2*cos(w*t)"),),
        description="Two-DOF quarter car, nonlinear suspension spring and damper, exciter on the body",
        units=(("ms", "kg"), ("mu", "kg"), ("ks", "N/m"), ("ks2", "N/m^2"), ("ks3", "N/m^3"),
               ("cs", "N s/m"), ("cs2", "N s^2/m^2"), ("kt", "N/m"), ("ct", "N s/m"), ("me", "kg m")),
    )


def half_car_4dof() -> Model:
    """Four-DOF half car driven by the road: body heave z (m) and pitch th (rad), front and
    rear wheel hops zf, zr (m). Small pitch angles; suspension deflections sf = z - a th - zf
    (front, a m ahead of the centre of mass) and sr = z + b th - zr (rear, b m behind). Both
    wheels run over the same road at speed V, so the rear input is the front one delayed by
    the wheelbase travel time (a + b) / V::

        mb z''  + Ff + Fr                                = 0
        Ib th'' - a Ff + b Fr                            = 0
        mf zf'' - Ff + ctf (zf' - yf') + ktf (zf - yf)   = 0
        mr zr'' - Fr + ctr (zr' - yr') + ktr (zr - yr)   = 0
        Fi = ks_i si + ks3 si^3 + cs_i si' + cs2 si'^2
        yf = Y cos(w t),  yr = Y cos(w t - w (a + b) / V)

    On a symmetric car (a = b, equal axles) heave is driven by yf + yr, which vanishes at
    w (a + b) / V = pi, 3 pi, ..., and pitch by yf - yr, which vanishes at 2 pi, 4 pi, ...
    (the wheelbase filter). Outputs: ``body_acc`` = z'' (m/s^2), ``pitch_acc`` = th''
    (rad/s^2), ``travel_f``, ``travel_r`` (the suspension deflections, m), ``tire_force_f``,
    ``tire_force_r`` (dynamic tire loads, N, positive in compression) and
    ``tire_load_ratio_f``, ``tire_load_ratio_r`` (over the static axle loads
    (mb b / (a + b) + mf) g and (mb a / (a + b) + mr) g, g = 9.81 m/s^2).

    ========= ======= ========= =========================================================
    name      default unit      meaning / source
    ========= ======= ========= =========================================================
    mb        730     kg        half of a 1460 kg car (as quarter-vehicle)
    Ib        1230    kg m^2    pitch inertia of that half body (typical mid-size car)
    mf, mr    40      kg        front and rear wheel masses
    a, b      1.2/1.4 m         centre of mass to front / rear axle
    ksf, ksr  19.96e3 N/m       suspension springs (docs/design.md section 1)
    ks3       7.2e6   N/m^3     cubic hardening of both suspensions (as quarter-vehicle)
    csf, csr  1000    N s/m     linear shock-absorber damping
    cs2       300     N s^2/m^2 quadratic shock-absorber damping (as quarter-vehicle)
    ktf, ktr  175.5e3 N/m       tire stiffness (docs/design.md section 1)
    ctf, ctr  50      N s/m     tire damping (as quarter-car-2dof)
    Y         0.01    m         road amplitude (as quarter-car-2dof)
    V         20      m/s       vehicle speed (72 km/h); wheelbase delay (a + b) / V = 0.13 s
    ========= ======= ========= =========================================================
    """
    front_load = f"((mb*b/(a + b) + mf)*{GRAVITY})"
    rear_load = f"((mb*a/(a + b) + mr)*{GRAVITY})"
    tire_f = "ktf*(yf - zf) + ctf*(yf_dot - zf_dot)"
    tire_r = "ktr*(yr - zr) + ctr*(yr_dot - zr_dot)"
    return Model(
        name="half-car-4dof",
        coordinates=("z", "th", "zf", "zr"),
        parameters=(("mb", 730.0), ("Ib", 1230.0), ("mf", 40.0), ("mr", 40.0), ("a", 1.2),
                    ("b", 1.4), ("ksf", 19.96e3), ("ksr", 19.96e3), ("ks3", 7.2e6),
                    ("csf", 1000.0), ("csr", 1000.0), ("cs2", 300.0), ("ktf", 175.5e3),
                    ("ktr", 175.5e3), ("ctf", 50.0), ("ctr", 50.0), ("Y", 0.01), ("V", 20.0)),
        kinetic="mb*z_dot**2/2 + Ib*th_dot**2/2 + mf*zf_dot**2/2 + mr*zr_dot**2/2",
        potential=("ksf*(z - a*th - zf)**2/2 + ks3*(z - a*th - zf)**4/4"
                   " + ksr*(z + b*th - zr)**2/2 + ks3*(z + b*th - zr)**4/4"
                   " + ktf*(zf - yf)**2/2 + ktr*(zr - yr)**2/2"),
        dissipation=("csf*(z_dot - a*th_dot - zf_dot)**2/2 + cs2*(z_dot - a*th_dot - zf_dot)**3/3"
                     " + csr*(z_dot + b*th_dot - zr_dot)**2/2 + cs2*(z_dot + b*th_dot - zr_dot)**3/3"
                     " + ctf*(zf_dot - yf_dot)**2/2 + ctr*(zr_dot - yr_dot)**2/2"),
        description="Four-DOF half car driven by the road: heave, pitch and two wheel hops, wheelbase delay",
        units=(("mb", "kg"), ("Ib", "kg m^2"), ("mf", "kg"), ("mr", "kg"), ("a", "m"), ("b", "m"),
               ("ksf", "N/m"), ("ksr", "N/m"), ("ks3", "N/m^3"), ("csf", "N s/m"), ("csr", "N s/m"),
               ("cs2", "N s^2/m^2"), ("ktf", "N/m"), ("ktr", "N/m"), ("ctf", "N s/m"), ("ctr", "N s/m"),
               ("Y", "m"), ("V", "m/s"), ("yf", "m"), ("yr", "m"), ("body_acc", "m/s^2"),
               ("pitch_acc", "rad/s^2"), ("travel_f", "m"), ("travel_r", "m"), ("tire_force_f", "N"),
               ("tire_force_r", "N"), ("tire_load_ratio_f", "1"), ("tire_load_ratio_r", "1")),
        inputs=(("yf", "Y*cos(w*t)"), ("yr", "Y*cos(w*t - w*(a + b)/V)")),
        outputs=(("body_acc", "z_ddot"), ("pitch_acc", "th_ddot"),
                 ("travel_f", "z - a*th - zf"), ("travel_r", "z + b*th - zr"),
                 ("tire_force_f", tire_f), ("tire_force_r", tire_r),
                 ("tire_load_ratio_f", f"({tire_f})/{front_load}"),
                 ("tire_load_ratio_r", f"({tire_r})/{rear_load}")),
    )


PRESETS = {
    "quarter-vehicle": quarter_vehicle,
    "duffing": duffing,
    "quarter-car-2dof": quarter_car_2dof,
    "quarter-car-2dof-exciter": quarter_car_2dof_exciter,
    "half-car-4dof": half_car_4dof,
}
