//! Key expressions (proto/README.md): `<namespace>/<root>/v1/...`. A plain `v1` chunk, not `@v1`:
//! `@` chunks are invisible to `**` subscribers.

use crate::validate::{ValidationError, identifier};

/// The id of one exchange: the request id within its owner's key space (`<owner>/<rid>`, or
/// `<rid>` for an anonymous request). Every per-request answer key ends in it, so an owner's
/// answers sit under `…/targeting/<kind>/<owner>/`, and the same request id from two owners is
/// two requests that cannot collide.
pub fn exchange_id(owner: Option<&str>, request_id: &str) -> String {
    match owner {
        Some(o) => format!("{o}/{request_id}"),
        None => request_id.to_string(),
    }
}

fn with_owner(key: String, owner: Option<&str>) -> String {
    match owner {
        Some(o) => format!("{key}/{o}"),
        None => key,
    }
}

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
    /// The anonymous request key (no owner chunk): for a bus without authentication.
    pub fn request(&self) -> String {
        format!("{}/targeting/request", self.prefix)
    }
    pub fn cancel(&self) -> String {
        format!("{}/targeting/cancel", self.prefix)
    }
    /// Where `owner` puts its requests (`…/targeting/request/<owner>`), or the anonymous key.
    /// A router's ACL lets each authenticated identity put only on its own.
    pub fn request_of(&self, owner: Option<&str>) -> String {
        with_owner(self.request(), owner)
    }
    pub fn cancel_of(&self, owner: Option<&str>) -> String {
        with_owner(self.cancel(), owner)
    }
    /// Every request key, anonymous and owned (`**` matches zero chunks too).
    pub fn request_all(&self) -> String {
        format!("{}/**", self.request())
    }
    pub fn cancel_all(&self) -> String {
        format!("{}/**", self.cancel())
    }
    /// The owner named by a request or cancel key: `None` for the anonymous key. A key with
    /// more than one chunk after `request`/`cancel`, or an owner that is not an identifier, is
    /// refused naming `key`.
    pub fn owner_of<'k>(&self, key: &'k str) -> Result<Option<&'k str>, ValidationError> {
        let base = [self.request(), self.cancel()];
        let rest = base.iter().find_map(|b| key.strip_prefix(b.as_str())).ok_or_else(|| ValidationError {
            field: "key".into(),
            reason: format!("{key} is not a request or cancel key"),
        })?;
        match rest.strip_prefix('/') {
            None if rest.is_empty() => Ok(None),
            Some(owner) if !owner.contains('/') => {
                identifier("key", owner)?;
                Ok(Some(owner))
            }
            _ => Err(ValidationError {
                field: "key".into(),
                reason: format!("{key}: one owner chunk after request/ or cancel/ is allowed"),
            }),
        }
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
    /// A feasibility map's cells as decided ([`crate::MapProgress`]).
    pub fn map_progress(&self, request_id: &str) -> String {
        format!("{}/targeting/map_progress/{request_id}", self.prefix)
    }
    /// A feasibility map's every cell at the end ([`crate::FeasibilityGrid`]).
    pub fn map(&self, request_id: &str) -> String {
        format!("{}/targeting/map/{request_id}", self.prefix)
    }
    pub fn burn(&self, vehicle: &str) -> String {
        format!("{}/guidance/burn/{vehicle}", self.prefix)
    }
    pub fn plan(&self, vehicle: &str) -> String {
        format!("{}/guidance/plan/{vehicle}", self.prefix)
    }
    pub fn signature(&self, vehicle: &str) -> String {
        format!("{}/guidance/signature/{vehicle}", self.prefix)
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
