//! The Zenoh configuration of the daemon and the client.
//!
//! Without a JSON5 file: peer mode, listen on `tcp/127.0.0.1:7447`, multicast and gossip
//! scouting off, so nothing leaves the machine and peers meet only by explicit endpoints.
//! With a file, the file is taken as written and the TOML's `mode`/`listen`/`connect`, when
//! set, override it.

use super::BusError;
use crate::service::config::{DEFAULT_LISTEN_ENDPOINT, ZenohSection, read_private_file};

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
    // A JSON5 file that holds secrets itself must be as private as a password file.
    let set = |c: &zenoh::Config, key: &str| c.get_json(key).ok().filter(|v| v != "null");
    // (Zenoh hides its `*_base64` TLS fields from `get_json`: keep keys in files, checked below.)
    if let Some(path) = section.config_file.as_deref().filter(|_| set(&c, "transport/auth/usrpwd/password").is_some()) {
        read_private_file(path, "zenoh.config_file (it holds transport.auth.usrpwd.password)")
            .map_err(BusError::Config)?;
    }
    if let Some(user) = &section.user {
        let password = password(section.password_file.as_deref())?;
        insert(&mut c, "transport/auth/usrpwd/user", &serde_json::to_string(user).unwrap_or_default())?;
        insert(&mut c, "transport/auth/usrpwd/password", &serde_json::to_string(&password).unwrap_or_default())?;
    } else if section.password_file.is_some() {
        return Err(BusError::Config("zenoh.password_file is set without zenoh.user".into()));
    }
    refuse_unenforceable(&c)?;
    // So must the files it names that hold secrets.
    for key in [
        "transport/auth/usrpwd/dictionary_file",
        "transport/link/tls/listen_private_key",
        "transport/link/tls/connect_private_key",
    ] {
        if let Some(value) = set(&c, key) {
            let path: String = serde_json::from_str(&value).unwrap_or_default();
            read_private_file(std::path::Path::new(&path), &key.replace('/', ".")).map_err(BusError::Config)?;
        }
    }
    Ok(c)
}

/// The environment variable a password comes from when no file is configured.
pub const PASSWORD_ENV: &str = "LUNAR_TARGETD_ZENOH_PASSWORD";

/// The daemon's Zenoh password: the first line of `file`, else [`PASSWORD_ENV`].
fn password(file: Option<&std::path::Path>) -> Result<String, BusError> {
    let text = match file {
        Some(path) => read_private_file(path, "zenoh.password_file").map_err(BusError::Config)?,
        None => std::env::var(PASSWORD_ENV).map_err(|_| {
            BusError::Config(format!("zenoh.user is set but neither zenoh.password_file nor {PASSWORD_ENV} is"))
        })?,
    };
    let password = text.lines().next().unwrap_or_default().to_string();
    if password.is_empty() {
        return Err(BusError::Config("the zenoh password is empty".into()));
    }
    Ok(password)
}

/// The link protocols this build of Zenoh carries (`Cargo.toml`: `transport_tcp`,
/// `transport_unixsock-stream`, `transport_tls`).
const BUILT_PROTOCOLS: [&str; 3] = ["tcp", "unixsock-stream", "tls"];

/// A config that asks for protection this build cannot give is an error at start-up, never
/// ignored: Zenoh accepts a `transport.auth.pubkey` section without the `auth_pubkey` feature and
/// then authenticates nobody, and a `tls/` endpoint fails only when it is opened. (`auth_usrpwd`
/// is built in: user/password authentication is enforced.)
fn refuse_unenforceable(c: &zenoh::Config) -> Result<(), BusError> {
    let set = |key: &str| {
        c.get_json(key).ok().and_then(|v| serde_json::from_str::<serde_json::Value>(&v).ok()).filter(|v| !v.is_null())
    };
    for (key, feature) in [
        ("transport/auth/pubkey/public_key_pem", "auth_pubkey"),
        ("transport/auth/pubkey/private_key_file", "auth_pubkey"),
    ] {
        if set(key).is_some() {
            return Err(BusError::Config(format!(
                "{key} is set, but this build of Zenoh has no `{feature}`: refusing to start rather than run without the \
                 protection the config asks for"
            )));
        }
    }
    for key in ["listen/endpoints", "connect/endpoints"] {
        let mut endpoints = Vec::new();
        if let Some(v) = set(key) {
            collect_strings(&v, &mut endpoints);
        }
        for e in endpoints {
            let protocol = e.split('/').next().unwrap_or_default();
            if !BUILT_PROTOCOLS.contains(&protocol) {
                return Err(BusError::Config(format!(
                    "{key}: {e}: this build of Zenoh carries only {} links (no `{protocol}`)",
                    BUILT_PROTOCOLS.join(" and ")
                )));
            }
        }
    }
    Ok(())
}

/// Endpoint lists may be per mode (`{ router: [...], peer: [...] }`): every string in a value.
fn collect_strings(v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::String(s) => out.push(s.clone()),
        serde_json::Value::Array(a) => a.iter().for_each(|x| collect_strings(x, out)),
        serde_json::Value::Object(o) => o.values().for_each(|x| collect_strings(x, out)),
        _ => {}
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn from_json5(text: &str) -> Result<zenoh::Config, BusError> {
        let dir = std::env::temp_dir().join(format!("lt-zconf-{}-{}", std::process::id(), text.len()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("z.json5");
        std::fs::write(&path, text).unwrap();
        zenoh_config(&ZenohSection { config_file: Some(path), ..ZenohSection::default() })
    }

    /// Issue 16: authentication the build cannot enforce fails at start-up, naming the key.
    #[test]
    fn a_config_asking_for_protection_this_build_lacks_is_refused() {
        let e = from_json5(r#"{ transport: { auth: { pubkey: { public_key_pem: "x" } } } }"#).unwrap_err();
        assert!(
            e.to_string().contains("transport/auth/pubkey/public_key_pem") && e.to_string().contains("auth_pubkey"),
            "{e}"
        );
        let e = from_json5(r#"{ listen: { endpoints: ["ws/127.0.0.1:7447"] } }"#).unwrap_err();
        assert!(e.to_string().contains("ws/127.0.0.1:7447") && e.to_string().contains("no `ws`"), "{e}");
        assert!(from_json5(r#"{ listen: { endpoints: ["tls/127.0.0.1:7447"] } }"#).is_ok(), "TLS is built in");
        let e =
            from_json5(r#"{ mode: "peer", connect: { endpoints: { peer: ["quic/10.0.0.1:7447"] } } }"#).unwrap_err();
        assert!(e.to_string().contains("quic"), "{e}");
        assert!(
            from_json5(r#"{ listen: { endpoints: ["tcp/127.0.0.1:7447", "unixsock-stream//tmp/x.sock"] } }"#).is_ok()
        );
        assert!(zenoh_config(&ZenohSection::default()).is_ok());
    }
}

#[cfg(test)]
mod secret_tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn file(tag: &str, text: &str, mode: u32) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("lt-secret-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(tag);
        std::fs::write(&path, text).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        path
    }

    /// Issue 16 item 5: a password comes from a private file (or the environment), never from
    /// the TOML; a secret in a file others can read stops the start.
    #[test]
    fn passwords_come_from_private_files_only() {
        let section =
            |password_file| ZenohSection { user: Some("lunar-targetd".into()), password_file, ..Default::default() };
        let c = zenoh_config(&section(Some(file("pw-ok", "s3cret\n", 0o600)))).unwrap();
        assert_eq!(c.get_json("transport/auth/usrpwd/user").unwrap(), "\"lunar-targetd\"");
        assert_eq!(c.get_json("transport/auth/usrpwd/password").unwrap(), "\"s3cret\"");
        let e = zenoh_config(&section(Some(file("pw-open", "s3cret\n", 0o644)))).unwrap_err();
        assert!(e.to_string().contains("mode 644") && e.to_string().contains("zenoh.password_file"), "{e}");
        let e = zenoh_config(&section(Some(file("pw-empty", "\n", 0o600)))).unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let orphan = ZenohSection { password_file: Some(file("pw-orphan", "x", 0o600)), ..Default::default() };
        assert!(zenoh_config(&orphan).unwrap_err().to_string().contains("without zenoh.user"));
        let inline = r#"{ transport: { auth: { usrpwd: { user: "u", password: "p" } } } }"#;
        for (mode, ok) in [(0o644, false), (0o600, true)] {
            let s = ZenohSection {
                config_file: Some(file(&format!("z-{mode:o}.json5"), inline, mode)),
                ..Default::default()
            };
            assert_eq!(zenoh_config(&s).is_ok(), ok, "JSON5 with an inline password, mode {mode:o}");
        }
    }
}
