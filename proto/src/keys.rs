//! Key expressions (proto/README.md): `<namespace>/<root>/v1/...`. A plain `v1` chunk, not `@v1`:
//! `@` chunks are invisible to `**` subscribers.

use crate::validate::{ValidationError, identifier};

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Keys {
    prefix: String,
}

impl Keys {
    /// `root` defaults to `lunar`; `namespace`, if given, goes in front (one or more chunks).
    pub fn new(root: &str, namespace: Option<&str>) -> Result<Self, ValidationError> {
        identifier("root", root)?;
        let prefix = match namespace {
            Some(ns) => {
                for chunk in ns.split('/') {
                    identifier("namespace", chunk)?;
                }
                format!("{ns}/{root}/v1")
            }
            None => format!("{root}/v1"),
        };
        Ok(Self { prefix })
    }

    pub fn nav_state(&self, vehicle: &str) -> String {
        format!("{}/nav/state/{vehicle}", self.prefix)
    }
    pub fn nav_state_all(&self) -> String {
        format!("{}/nav/state/*", self.prefix)
    }
    pub fn clock(&self) -> String {
        format!("{}/clock", self.prefix)
    }
    pub fn request(&self) -> String {
        format!("{}/targeting/request", self.prefix)
    }
    pub fn cancel(&self) -> String {
        format!("{}/targeting/cancel", self.prefix)
    }
    pub fn ack(&self, request_id: &str) -> String {
        format!("{}/targeting/ack/{request_id}", self.prefix)
    }
    pub fn feedback(&self, request_id: &str) -> String {
        format!("{}/targeting/feedback/{request_id}", self.prefix)
    }
    pub fn result(&self, request_id: &str) -> String {
        format!("{}/targeting/result/{request_id}", self.prefix)
    }
    pub fn progress(&self, request_id: &str) -> String {
        format!("{}/targeting/progress/{request_id}", self.prefix)
    }
    pub fn grid(&self, request_id: &str) -> String {
        format!("{}/targeting/grid/{request_id}", self.prefix)
    }
    pub fn burn(&self, vehicle: &str) -> String {
        format!("{}/guidance/burn/{vehicle}", self.prefix)
    }
    pub fn plan(&self, vehicle: &str) -> String {
        format!("{}/guidance/plan/{vehicle}", self.prefix)
    }
    pub fn housekeeping(&self, instance: &str) -> String {
        format!("{}/targeting/{instance}/hk", self.prefix)
    }
    pub fn event(&self, instance: &str) -> String {
        format!("{}/targeting/{instance}/event", self.prefix)
    }
    pub fn alive(&self, instance: &str) -> String {
        format!("{}/targeting/{instance}/alive", self.prefix)
    }
}
