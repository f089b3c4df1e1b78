//! A certificate authority made fresh per test or bench run (rcgen, ECDSA P-256), the
//! certificates it issues, and a Zenoh TLS client's settings. No private key is ever committed.
#![allow(dead_code)]

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

/// Writes a file only its owner can read (a key, a password, a credentials dictionary).
pub fn private(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).unwrap();
}

/// A rig's certificate authority and the certificates it issues.
pub struct Pki {
    pub dir: PathBuf,
    ca: rcgen::Certificate,
    ca_key: rcgen::KeyPair,
}

impl Pki {
    pub fn new(dir: &Path, name: &str) -> Self {
        let ca_key = rcgen::KeyPair::generate().unwrap();
        let mut params = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
        params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
        params.distinguished_name.push(rcgen::DnType::CommonName, name);
        let ca = params.self_signed(&ca_key).unwrap();
        let dir = dir.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("ca.pem"), ca.pem()).unwrap();
        Self { dir, ca, ca_key }
    }

    pub fn ca_pem(&self) -> PathBuf {
        self.dir.join("ca.pem")
    }

    /// A certificate with common name `cn` (valid for localhost): (certificate, private key).
    pub fn issue(&self, cn: &str) -> (PathBuf, PathBuf) {
        let key = rcgen::KeyPair::generate().unwrap();
        let mut params = rcgen::CertificateParams::new(vec!["localhost".to_string()]).unwrap();
        params.distinguished_name.push(rcgen::DnType::CommonName, cn);
        let cert = params.signed_by(&key, &self.ca, &self.ca_key).unwrap();
        let (cert_path, key_path) = (self.dir.join(format!("{cn}.pem")), self.dir.join(format!("{cn}-key.pem")));
        std::fs::write(&cert_path, cert.pem()).unwrap();
        private(&key_path, &key.serialize_pem());
        (cert_path, key_path)
    }
}

/// Inserts a TLS client's certificate, key and trusted CA into a Zenoh config.
pub fn tls_client(c: &mut zenoh::Config, ca: &Path, (cert, key): &(PathBuf, PathBuf)) {
    let json = |p: &Path| serde_json::to_string(p).unwrap();
    c.insert_json5("transport/link/tls/root_ca_certificate", &json(ca)).unwrap();
    c.insert_json5("transport/link/tls/connect_certificate", &json(cert)).unwrap();
    c.insert_json5("transport/link/tls/connect_private_key", &json(key)).unwrap();
    // Without it a Zenoh client does not show its certificate.
    c.insert_json5("transport/link/tls/enable_mtls", "true").unwrap();
}
