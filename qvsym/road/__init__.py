"""Road profiles: the input a car drives over, described without any model.

:mod:`~qvsym.road.iso8608` the ISO 8608 classes, the road PSD and the coherence of two
tracks; :mod:`~qvsym.road.profile` ``RoadProfile`` (random synthesis, measured profiles,
obstacles, Welch PSD and class fit); :mod:`~qvsym.road.obstacles` the shapes of humps,
tables, potholes and steps and the Fourier series of their trains; :mod:`~qvsym.road.profile_io`
CSV reading and writing. The responses of a car to a road live in :mod:`qvsym.vehicle`.

Imports: the base modules only.
"""
