pub mod astro;
pub mod propagate;
pub mod solve;
pub mod target;
