"""Navigation maths: the Earth model and normal gravity, attitude, the strapdown mechanization (SPEC section 3)
and interpolation of navigation states."""
