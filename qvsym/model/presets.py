"""Preset models (docs/design.md sections 1-2). Each preset is a function returning a Model;
its docstring gives the equation, the meaning and units of every parameter, and where the
default values come from. ``PRESETS`` maps the preset names to these functions. Tests use
them as shared fixtures.
"""

from __future__ import annotations

from qvsym.model.core import Model

__all__ = ["PRESETS", "quarter_vehicle", "duffing", "quarter_car_2dof", "half_car_4dof"]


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


def quarter_car_2dof() -> Model:
    """Two-DOF quarter car with a nonlinear suspension, the exciter on the body.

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
        name="quarter-car-2dof",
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
    """Four-DOF half car: body heave z (m) and pitch th (rad), front and rear wheel hops
    zf, zr (m). Small pitch angles; suspension deflections sf = z - a th - zf (front, a m
    ahead of the centre of mass) and sr = z + b th - zr (rear, b m behind)::

        mb z''  + Ff + Fr                 = me w^2 cos(w t)
        Ib th'' - a Ff + b Fr             = -xe me w^2 cos(w t)
        mf zf'' - Ff + ctf zf' + ktf zf   = 0
        mr zr'' - Fr + ctr zr' + ktr zr   = 0
        Fi = ks_i si + ks3 si^3 + cs_i si' + cs2 si'^2

    The exciter sits xe m ahead of the centre of mass.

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
    ctf, ctr  50      N s/m     tire damping (as quarter-car-2dof); without it the mode in
                                which body and wheels move together on the tires (no
                                suspension deflection, ~20.8 rad/s) would be undamped
    me        11      kg m      exciter unbalance (twice quarter-vehicle's, half a car)
    xe        0.3     m         exciter position ahead of the centre of mass
    ========= ======= ========= =========================================================
    """
    return Model(
        name="half-car-4dof",
        coordinates=("z", "th", "zf", "zr"),
        parameters=(("mb", 730.0), ("Ib", 1230.0), ("mf", 40.0), ("mr", 40.0), ("a", 1.2),
                    ("b", 1.4), ("ksf", 19.96e3), ("ksr", 19.96e3), ("ks3", 7.2e6),
                    ("csf", 1000.0), ("csr", 1000.0), ("cs2", 300.0), ("ktf", 175.5e3),
                    ("ktr", 175.5e3), ("ctf", 50.0), ("ctr", 50.0), ("me", 11.0), ("xe", 0.3)),
        kinetic="mb*z_dot**2/2 + Ib*th_dot**2/2 + mf*zf_dot**2/2 + mr*zr_dot**2/2",
        potential=("ksf*(z - a*th - zf)**2/2 + ks3*(z - a*th - zf)**4/4"
                   " + ksr*(z + b*th - zr)**2/2 + ks3*(z + b*th - zr)**4/4"
                   " + ktf*zf**2/2 + ktr*zr**2/2"),
        dissipation=("csf*(z_dot - a*th_dot - zf_dot)**2/2 + cs2*(z_dot - a*th_dot - zf_dot)**3/3"
                     " + csr*(z_dot + b*th_dot - zr_dot)**2/2 + cs2*(z_dot + b*th_dot - zr_dot)**3/3"
                     " + ctf*zf_dot**2/2 + ctr*zr_dot**2/2"),
        forces=(("z", "me*w**2*cos(w*t)"), ("th", "-xe*me*w**2*cos(w*t)")),
        description="Four-DOF half car: heave, pitch and two wheel hops, exciter on the body",
        units=(("mb", "kg"), ("Ib", "kg m^2"), ("mf", "kg"), ("mr", "kg"), ("a", "m"), ("b", "m"),
               ("ksf", "N/m"), ("ksr", "N/m"), ("ks3", "N/m^3"), ("csf", "N s/m"), ("csr", "N s/m"),
               ("cs2", "N s^2/m^2"), ("ktf", "N/m"), ("ktr", "N/m"), ("ctf", "N s/m"), ("ctr", "N s/m"),
               ("me", "kg m"), ("xe", "m")),
    )


PRESETS = {
    "quarter-vehicle": quarter_vehicle,
    "duffing": duffing,
    "quarter-car-2dof": quarter_car_2dof,
    "half-car-4dof": half_car_4dof,
}
