"""A 7-DOF full car for road studies: body heave, pitch and roll, four wheel hops.

Coordinates: z (m, body heave at the centre of mass, up), th (rad, pitch), ph (rad, roll),
z_fl, z_fr, z_rl, z_rr (m, wheel hops). Small angles; the body moves at a corner by
z - a th (front, a m ahead of the centre of mass) or z + b th (rear, b m behind), plus
(tw / 2) ph on the left and minus it on the right, tw the track width. The corner's
suspension deflection s_i is that body motion minus the wheel's, and each corner has the
suspension of ``half-car-4dof`` (linear spring, cubic hardening, linear and quadratic
damping) and a linear tyre on its road input y_i::

    F_i = ks_i s_i + ks3 s_i^3 + cs_i s_i' + cs2 s_i'^2,   tyre kt_i (z_i - y_i) + ct_i (z_i' - y_i')

The inputs are named ``y_fl``, ``y_fr``, ``y_rl``, ``y_rr``: the road driver runs the ``_fr`` and
``_rr`` wheels on the right track, the others on the left one, and reads the rear wheels'
distance a + b behind the front from their expressions (``Y*cos(w*t - w*(a + b)/V)``), so on a
road the rear wheels see the front road a wheelbase later without the user writing it. In
harmonic balance (the expressions) both tracks carry the same sinusoid.

On identical left and right tracks the roll stays zero and the full car with mb = 2 x 730 kg
and Iy = 2 x 1230 kg m^2 moves exactly as ``half-car-4dof`` (tested). Outputs: ``body_acc``,
``pitch_acc``, ``roll_acc``, ``seat_acc`` (vertical acceleration at the seat, xs m ahead of and
ys m to the left of the centre of mass), ``travel_<corner>`` and ``tire_load_ratio_<corner>``
(dynamic tyre load over the static corner load, g = 9.81 m/s^2).

========= ======= ========= =========================================================
name      default unit      meaning / source
========= ======= ========= =========================================================
mb        1460    kg        body (as quarter-vehicle: four quarters of 365 kg)
Iy        2460    kg m^2    pitch inertia (twice the half car's 1230)
Ix        480     kg m^2    roll inertia (typical mid-size car)
mf, mr    40      kg        front and rear wheel masses (each)
a, b      1.2/1.4 m         centre of mass to front / rear axle (as half-car-4dof)
tw        1.5     m         track width
ksf, ksr  19.96e3 N/m       suspension springs (docs/design.md section 1)
ks3       7.2e6   N/m^3     cubic hardening (as half-car-4dof)
csf, csr  1000    N s/m     linear damping (as half-car-4dof)
cs2       300     N s^2/m^2 quadratic damping (as half-car-4dof)
ktf, ktr  175.5e3 N/m       tyre stiffness; ctf, ctr 50 N s/m tyre damping
xs, ys    0.3/0.4 m         driver's seat ahead of / left of the centre of mass
Y, V      0.01 m, 20 m/s    harmonic road amplitude and the speed of the wheelbase delay
========= ======= ========= =========================================================
"""

from __future__ import annotations

from qvsym.model.core import Model

__all__ = ["full_car_7dof", "CORNERS"]

GRAVITY = 9.81
#: corner -> (axle, side): the input, wheel coordinate and output suffixes
CORNERS = {"fl": ("f", +1), "fr": ("f", -1), "rl": ("r", +1), "rr": ("r", -1)}


def full_car_7dof() -> Model:
    """The 7-DOF full car (module docstring)."""
    kinetic = ["mb*z_dot**2/2", "Iy*th_dot**2/2", "Ix*ph_dot**2/2"]
    potential, dissipation, outputs, units = [], [], [], []
    for c, (axle, side) in CORNERS.items():
        lever = "- a*th" if axle == "f" else "+ b*th"
        roll = "+ tw/2*ph" if side > 0 else "- tw/2*ph"
        s = f"(z {lever} {roll} - z_{c})"
        sd = f"(z_dot {lever.replace('th', 'th_dot')} {roll.replace('ph', 'ph_dot')} - z_{c}_dot)"
        m = f"m{axle}"
        kinetic.append(f"{m}*z_{c}_dot**2/2")
        potential.append(f"ks{axle}*{s}**2/2 + ks3*{s}**4/4 + kt{axle}*(z_{c} - y_{c})**2/2")
        dissipation.append(f"cs{axle}*{sd}**2/2 + cs2*{sd}**3/3 + ct{axle}*(z_{c}_dot - y_{c}_dot)**2/2")
        share = "b" if axle == "f" else "a"
        load = f"((mb*{share}/(a + b)/2 + {m})*{GRAVITY})"
        tire = f"kt{axle}*(y_{c} - z_{c}) + ct{axle}*(y_{c}_dot - z_{c}_dot)"
        outputs += [(f"travel_{c}", s.strip("()")), (f"tire_load_ratio_{c}", f"({tire})/{load}")]
        units += [(f"y_{c}", "m"), (f"travel_{c}", "m"), (f"tire_load_ratio_{c}", "1")]
    outputs = [("body_acc", "z_ddot"), ("pitch_acc", "th_ddot"), ("roll_acc", "ph_ddot"),
               ("seat_acc", "z_ddot - xs*th_ddot + ys*ph_ddot")] + outputs
    units += [("body_acc", "m/s^2"), ("pitch_acc", "rad/s^2"), ("roll_acc", "rad/s^2"), ("seat_acc", "m/s^2")]
    delayed = "Y*cos(w*t - w*(a + b)/V)"
    return Model(
        name="full-car-7dof",
        coordinates=("z", "th", "ph", "z_fl", "z_fr", "z_rl", "z_rr"),
        parameters=(("mb", 1460.0), ("Iy", 2460.0), ("Ix", 480.0), ("mf", 40.0), ("mr", 40.0), ("a", 1.2),
                    ("b", 1.4), ("tw", 1.5), ("ksf", 19.96e3), ("ksr", 19.96e3), ("ks3", 7.2e6), ("csf", 1000.0),
                    ("csr", 1000.0), ("cs2", 300.0), ("ktf", 175.5e3), ("ktr", 175.5e3), ("ctf", 50.0),
                    ("ctr", 50.0), ("xs", 0.3), ("ys", 0.4), ("Y", 0.01), ("V", 20.0)),
        kinetic=" + ".join(kinetic),
        potential=" + ".join(potential),
        dissipation=" + ".join(dissipation),
        description="Seven-DOF full car on the road: heave, pitch, roll, four wheel hops, wheelbase delay",
        units=tuple(units) + (("mb", "kg"), ("Iy", "kg m^2"), ("Ix", "kg m^2"), ("mf", "kg"), ("mr", "kg"),
                              ("a", "m"), ("b", "m"), ("tw", "m"), ("ksf", "N/m"), ("ksr", "N/m"),
                              ("ks3", "N/m^3"), ("csf", "N s/m"), ("csr", "N s/m"), ("cs2", "N s^2/m^2"),
                              ("ktf", "N/m"), ("ktr", "N/m"), ("ctf", "N s/m"), ("ctr", "N s/m"), ("xs", "m"),
                              ("ys", "m"), ("Y", "m"), ("V", "m/s")),
        inputs=(("y_fl", "Y*cos(w*t)"), ("y_fr", "Y*cos(w*t)"), ("y_rl", delayed), ("y_rr", delayed)),
        outputs=tuple(outputs),
    )
