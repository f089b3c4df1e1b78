//! Every integration test that needs no Zenoh session, in one binary: the seeds' oracles through
//! the engine and the façade, ephemerides against SPICE values and ANISE, the CLI's commands, the
//! pictures, and the service's intake driven without a transport. One binary links once; the old
//! layout's nine took most of a cold CI's build. `cargo test --no-default-features --test offline`
//! builds it without zenoh or tokio.
//!
//! The full DE421 kernels come from `kernels` (committed lunar kernels, the SPK from a pinned
//! registry package); nothing here reads outside the repository.

#[path = "../support/kernels.rs"]
mod kernels;
#[path = "../support/rng.rs"]
mod rng;

mod ephemeris;
mod forces;
mod free_return;
mod layers;
mod loi;
mod loi_requests;
mod picture_render;
mod pictures;
mod propagation;
mod service_inputs;
mod tli;
