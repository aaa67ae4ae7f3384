//! The hand frame from the sprawl's arcs: up = the arc normals' common perpendicular (toward the
//! target), origin the first long finger's MCP, y across the hand toward the thumb.

use super::*;

/// The hand frame (hand → target) and the up vector's common perpendicular from the long
/// fingers' arcs (`arcs[0]` the first long finger, index when present), in target coordinates.
/// Errors: parallel flexion planes (the fingers were not spread) or coinciding base joints.
pub fn hand_frame(side: Side, arcs: &[fit::Circle3], limits: &CalibrationLimits) -> Result<(RigidTransform, fit::CommonPerpendicular), CalibrationError> {
    // The up vector: common perpendicular of the arc-plane normals, pointing to the target.
    let normals: Vec<DVec3> = arcs.iter().map(|c| c.normal).collect();
    let perp = fit::common_perpendicular(&normals).map_err(|e| fail(None, format!("could not find the up vector: {e}")))?;
    if !(perp.conditioning >= limits.min_up_conditioning) {
        return Err(fail(
            None,
            format!(
                "the fingers' flexion planes are (nearly) parallel (conditioning {:.4} < {}): spread the fingers wide while moving them up and down",
                perp.conditioning, limits.min_up_conditioning
            ),
        ));
    }
    let mcp_mean = arcs.iter().map(|c| c.center).sum::<DVec3>() / arcs.len() as f64;
    let mut up = perp.direction.normalize();
    if up.dot(-mcp_mean) < 0.0 {
        up = -up;
    }

    // The frame: origin index MCP (or the first long finger), y toward the little finger (right hand: negated).
    let origin = arcs[0].center;
    let far = arcs.last().map(|c| c.center).unwrap_or(origin);
    let across = far - origin;
    let across = across - up * up.dot(across);
    if across.length() < 5.0 {
        return Err(fail(None, "the base joints of the fingers coincide: the arcs do not belong to different fingers"));
    }
    let toward_little = across.normalize();
    let y = match side {
        Side::Right => -toward_little,
        Side::Left => toward_little,
    };
    let z = up;
    let x = y.cross(z).normalize();
    let y = z.cross(x);
    let frame = RigidTransform::new(DMat3::from_cols(x, y, z), origin);
    Ok((frame, perp))
}
