//! One geometry vocabulary (nalgebra aliases), as parry's `math` module does.

/// Scalar type of every coordinate and distance.
pub type Real = f64;
/// A point in SUMO network coordinates (m).
pub type Point = nalgebra::Point2<Real>;
/// A displacement (m).
pub type Vector = nalgebra::Vector2<Real>;

pub fn point(x: Real, y: Real) -> Point {
    Point::new(x, y)
}

/// z-component of the 2-D cross product: > 0 when `b` is to the left of `a`.
pub fn cross(a: &Vector, b: &Vector) -> Real {
    a.x * b.y - a.y * b.x
}
