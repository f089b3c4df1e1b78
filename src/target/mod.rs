//! Mission targeting problems: TLI and mid-course (seed-000), free returns (seed-001 ch. 3).

pub mod free_return;
pub mod tli;
