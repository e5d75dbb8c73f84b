"""The floor: an infinite plane met by each pixel's ray in the shade pass, never rasterised.

:class:`FloorShader` answers what the geometry pass
(:mod:`engine.render.geometry`) asks of the floor at a pixel or a sample:
where the ray meets the plane, the pattern box-filtered over the pixel's
footprint, the light with the props' shadows, whether a shadow edge may cross
the pixel, and the fade into the background with distance.
"""

import numpy as np
import taichi as ti

from engine.sim import fields

vec2, vec3 = ti.math.vec2, ti.math.vec3

#: The floor's distance fade exp(-u) is tabulated over u in [0, FADE_RANGE] at FADE_SIZE steps.
FADE_RANGE, FADE_SIZE = 16.0, 2048


@ti.data_oriented
class FloorShader:
    """The scene's :class:`engine.render.looks.Floor` under its ``light``; ``balls`` are the geometry
    pass's (centre, radius, pattern, uniform) props, which cast shadows on it."""

    def __init__(self, floor, light, balls):
        self.height, self.tile, self.extent = floor.height, floor.tile, floor.extent
        self.pattern = floor.pattern.filtered_func()
        self.light_direction, self.light_intensity, self.ambient = light.direction, light.intensity, light.ambient
        self.balls = balls
        self.fade_table = fields.scalar(float, FADE_SIZE + 2)
        fields.fill(self.fade_table, np.exp(-np.arange(FADE_SIZE + 2) * (FADE_RANGE / FADE_SIZE)).astype(np.float32))

    @ti.func
    def distance(self, ray: vec3, eye: vec3) -> float:
        """View depth where ``ray`` (unit depth along forward) meets the floor plane, or -1 if it does not."""
        t = -1.0
        if ray.y * (self.height - eye.y) > 0.0:
            t = (self.height - eye.y) / ray.y
        return t

    @ti.func
    def albedo(self, ray: vec3, t: float, step_x: vec3, step_y: vec3, eye: vec3) -> vec3:
        """The floor pattern's mean over the footprint of a cell whose ray ``ray`` meets the floor at depth ``t``.

        ``step_x``, ``step_y``: the change of the ray across the cell. The ground
        point g = eye + r (h - eye.y) / r.y moves by t (s - r s.y / r.y) for a
        change s of the ray (the derivative of the ray-plane intersection), so the
        footprint is the parallelogram those two vectors span; the pattern is
        box-filtered over its bounding box in uv.
        """
        inverse_y = 1.0 / ray.y
        along_x = t * (step_x - ray * (step_x.y * inverse_y))
        along_y = t * (step_y - ray * (step_y.y * inverse_y))
        ground = eye + ray * t
        centre = vec2(ground.x, ground.z)
        half = 0.5 * (ti.abs(vec2(along_x.x, along_x.z)) + ti.abs(vec2(along_y.x, along_y.z)))
        inverse_tile = 1.0 / self.tile
        return self.pattern((centre - half) * inverse_tile, (centre + half) * inverse_tile)

    @ti.func
    def normal(self, eye: vec3) -> vec3:
        """The floor's normal on the side the eye at ``eye`` [m] sees."""
        return vec3(0.0, 1.0 if eye.y >= self.height else -1.0, 0.0)

    @ti.func
    def light(self, ground: vec3, eye: vec3) -> float:
        """The factor that lights the floor's albedo at world point ``ground``: diffuse, ambient and ball shadows.

        The floor's normal is constant, so the light is a factor on the albedo,
        as the geometry pass lights a surface. A ball's shadow along the light
        leaves only the ambient share; the sky a ball hides nearby (the solid
        angle it covers, roughly (r / d)^2) darkens the floor under it: it
        rests, not floats.
        """
        normal_y = 1.0
        if eye.y < self.height:
            normal_y = -1.0
        light = vec3(self.light_direction)
        diffuse = ti.max(normal_y * light.y, 0.0) * self.light_intensity
        factor = self.ambient + (1.0 - self.ambient) * diffuse
        for b, ball in ti.static(enumerate(self.balls)):
            centre, radius = vec3(ball[0]), ball[1]
            to_centre = centre - ground
            along = to_centre.dot(light)
            if along > 0.0 and (to_centre - along * light).norm() < radius:
                factor = self.ambient
            factor *= 1.0 - 0.6 * ti.min((radius / to_centre.norm()) ** 2, 1.0)
        return factor

    @ti.func
    def footprint_reach(self, ray: vec3, t: float, step_x: vec3, step_y: vec3) -> float:
        """A bound [m] on how far a pixel's samples' ground points lie from its centre's (see :meth:`albedo`).

        The samples sit a quarter pixel off the centre along each axis, so the
        linearised offset is at most (|along_x| + |along_y|) / 4; twice that
        leaves room for the curvature of the ray-plane map across the pixel.
        """
        inverse_y = 1.0 / ray.y
        along_x = t * (step_x - ray * (step_x.y * inverse_y))
        along_y = t * (step_y - ray * (step_y.y * inverse_y))
        return 0.5 * (along_x.norm() + along_y.norm())

    @ti.func
    def near_shadow_edge(self, ground: vec3, reach: float) -> bool:
        """Whether a ball's shadow edge may pass within ``reach`` [m] of the floor point ``ground``.

        Both tests of :meth:`light`, the distance from the ball's axis
        along the light and the distance along it, change by at most the
        distance the point moves (projections are 1-Lipschitz): farther than
        ``reach`` from both thresholds, every sample agrees with the centre.
        """
        near = False
        light = vec3(self.light_direction)
        for b, ball in ti.static(enumerate(self.balls)):
            to_centre = vec3(ball[0]) - ground
            along = to_centre.dot(light)
            if ti.abs(along) <= reach or ti.abs((to_centre - along * light).norm() - ball[1]) <= reach:
                near = True
        return near

    @ti.func
    def fade(self, ground: vec3, eye: vec3) -> float:
        """The floor's share left at ``ground`` after fading into the background with distance.

        The fade is what keeps the horizon, where squares shrink below a pixel,
        from aliasing. Past four extents (a share under 1.2e-7, below float32's
        step at 1, where a coverage of 1 - share would round to 1) it is 0: the
        far floor then adds no denormal colour for the resolve to grind through.
        exp(-u) is read from a table over [0, 16] with linear interpolation (the
        libm call cost a third of the floor's time): its error is under
        h^2 / 8 · max|exp''| = (16 / 2048)^2 / 8 = 7.7e-6, a 500th of an 8-bit level.
        """
        u = ((ground - eye).norm() / self.extent) ** 2
        out = 0.0
        if u < FADE_RANGE:
            position = u * (FADE_SIZE / FADE_RANGE)
            i = ti.i32(position)
            f = position - i
            out = self.fade_table[i] * (1.0 - f) + self.fade_table[i + 1] * f
        return out
