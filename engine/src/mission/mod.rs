//! Mission targeting problems: TLI and mid-course (seed-000), free returns (seed-001 ch. 3),
//! lunar-orbit insertion (seed-001 ch. 5–6: the estimate, the optimum in the CRTBP and DE421, finite and steered burns).
//!
//! - [`tli`]: the perilune predictor and the TLI formulations (coplanar seed, onboard);
//! - [`midcourse`]: the ΔV vector at a coast state that restores the perilune targets;
//! - [`free_return`]: Earth–Moon–Earth free returns in the CRTBP and DE421;
//! - [`loi`]: lunar-orbit insertion from a free return;
//! - [`burn`]: the impulsive burn every problem answers with.

pub mod burn;
pub mod free_return;
pub mod loi;
pub mod midcourse;
pub mod tli;
