pub mod astro;
pub mod propagate;
