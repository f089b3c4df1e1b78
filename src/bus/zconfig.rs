//! The Zenoh configuration of the daemon and the client.
//!
//! Without a JSON5 file: peer mode, listen on `tcp/127.0.0.1:7447`, multicast and gossip
//! scouting off, so nothing leaves the machine and peers meet only by explicit endpoints.
//! With a file, the file is taken as written and the TOML's `mode`/`listen`/`connect`, when
//! set, override it.

use super::BusError;
use crate::service::config::{DEFAULT_LISTEN_ENDPOINT, ZenohSection};

fn insert(c: &mut zenoh::Config, key: &str, value: &str) -> Result<(), BusError> {
    c.insert_json5(key, value).map_err(|e| BusError::Config(format!("{key} = {value}: {e}")))
}

fn endpoints_json(endpoints: &[String]) -> String {
    serde_json::to_string(endpoints).unwrap_or_else(|_| "[]".into())
}

pub fn zenoh_config(section: &ZenohSection) -> Result<zenoh::Config, BusError> {
    let mut c = match &section.config_file {
        Some(path) => {
            zenoh::Config::from_file(path).map_err(|e| BusError::Config(format!("{}: {e}", path.display())))?
        }
        None => {
            let mut c = zenoh::Config::default();
            insert(&mut c, "mode", "\"peer\"")?;
            insert(&mut c, "listen/endpoints", &endpoints_json(&[DEFAULT_LISTEN_ENDPOINT.to_string()]))?;
            insert(&mut c, "scouting/multicast/enabled", "false")?;
            insert(&mut c, "scouting/gossip/enabled", "false")?;
            c
        }
    };
    if let Some(mode) = &section.mode {
        insert(&mut c, "mode", &serde_json::to_string(mode).unwrap_or_default())?;
    }
    if let Some(listen) = &section.listen {
        insert(&mut c, "listen/endpoints", &endpoints_json(listen))?;
    }
    if let Some(connect) = &section.connect {
        insert(&mut c, "connect/endpoints", &endpoints_json(connect))?;
    }
    Ok(c)
}

/// A client-side config: peer mode, no listener, no scouting, connect to `endpoints`.
pub fn connect_only(endpoints: &[String]) -> Result<zenoh::Config, BusError> {
    let mut c = zenoh::Config::default();
    insert(&mut c, "mode", "\"peer\"")?;
    insert(&mut c, "listen/endpoints", "[]")?;
    insert(&mut c, "connect/endpoints", &endpoints_json(endpoints))?;
    insert(&mut c, "scouting/multicast/enabled", "false")?;
    insert(&mut c, "scouting/gossip/enabled", "false")?;
    Ok(c)
}
