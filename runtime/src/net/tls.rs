//! The cluster's certificates and the TLS configurations built from them.
//!
//! A cluster has one certificate authority, the [`ClusterCa`]: a self-signed CA certificate
//! (`ca.pem`) and its private key (`ca.key`, mode 0600, kept by whoever admits nodes). Every
//! node holds a [`NodeCredential`] (`NAME.pem` + `NAME.key`) signed by that CA, and the CA
//! certificate alone ([`CaCertificate`]) as its only trust anchor. Both ends of every
//! connection authenticate: [`server_config`] *requires* a client certificate chaining to the
//! cluster CA (mutual TLS), and [`client_config`] verifies the server against the same CA and
//! presents the node's own credential. Public web roots are never trusted, so only nodes
//! admitted to this cluster can join it.
//!
//! Only TLS 1.3 is offered (QUIC requires it anyway) and the ALPN protocol is [`ALPN`], so a
//! peer speaking something else fails the handshake instead of misreading frames. For local
//! runs (`--workers N` on one host), [`ClusterCa::ephemeral`] makes a CA that lives only in
//! memory and [`ClusterCa::issue_ephemeral`] credentials that are never written to disk.
//!
//! Node certificates name the node (a DNS name or an IP address) plus `localhost`,
//! `127.0.0.1` and `::1`, so any node can be reached over loopback. Certificates carry no
//! expiry worth speaking of (rcgen's default validity): a cluster is revoked by creating a new
//! CA.

use std::fs::{self, OpenOptions};
use std::io::Write;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose, SanType,
};
use rustls::crypto::CryptoProvider;
use rustls::server::WebPkiClientVerifier;
use rustls::RootCertStore;
use rustls_pki_types::pem::PemObject;
use rustls_pki_types::{CertificateDer, PrivateKeyDer};

/// The ALPN protocol identifier of grainflow's transport, version 1.
pub const ALPN: &[u8] = b"grainflow/1";

/// File name of the CA certificate inside a credential directory.
pub const CA_CERT_FILE: &str = "ca.pem";
/// File name of the CA private key inside a credential directory.
pub const CA_KEY_FILE: &str = "ca.key";

/// Common name of every cluster CA certificate.
const CA_COMMON_NAME: &str = "grainflow cluster CA";

/// Why certificates could not be created, read or turned into a TLS configuration.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// A file could not be read or written.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error (in the message, not repeated as a source).
        error: std::io::Error,
    },
    /// A file does not hold the expected PEM item.
    #[error("{}: not a PEM {what}: {error}", path.display())]
    Pem {
        /// The file.
        path: PathBuf,
        /// What was expected in it ("certificate", "private key").
        what: &'static str,
        /// The parser's complaint (in the message, not repeated as a source).
        error: rustls_pki_types::pem::Error,
    },
    /// A key or certificate file exists where a new CA would be written.
    #[error("{}: already exists; refusing to overwrite a cluster CA", path.display())]
    Exists {
        /// The existing file.
        path: PathBuf,
    },
    /// The node name cannot be used as a certificate name and a file name.
    #[error("invalid node name {name:?}: {why}")]
    InvalidName {
        /// The rejected name.
        name: String,
        /// What is wrong with it.
        why: &'static str,
    },
    /// Key generation, certificate signing or key parsing failed.
    #[error("{context}: {source}")]
    Certificate {
        /// What was being done.
        context: String,
        /// rcgen's error.
        #[source]
        source: rcgen::Error,
    },
    /// rustls rejected the certificates or settings.
    #[error("invalid TLS configuration: {0}")]
    Rustls(#[from] rustls::Error),
    /// rustls could not build a certificate verifier from the CA certificate.
    #[error("cannot verify peers against the cluster CA: {0}")]
    Verifier(#[from] rustls::server::VerifierBuilderError),
    /// The TLS configuration lacks the cipher suite QUIC needs for its initial packets.
    #[error("TLS configuration unusable for QUIC: {0}")]
    Quic(#[from] quinn::crypto::rustls::NoInitialCipherSuite),
}

/// The cluster CA's certificate: the one trust anchor of every node.
#[derive(Debug, Clone)]
pub struct CaCertificate {
    der: CertificateDer<'static>,
}

impl CaCertificate {
    /// Reads `dir/ca.pem`, the CA certificate every node holds.
    pub fn load(dir: &Path) -> Result<Self, TlsError> {
        let path = dir.join(CA_CERT_FILE);
        let bytes = read(&path)?;
        let der = CertificateDer::from_pem_slice(&bytes).map_err(|source| TlsError::Pem {
            path,
            what: "certificate",
            error: source,
        })?;
        Ok(Self { der })
    }

    /// The certificate in DER form.
    pub fn der(&self) -> &CertificateDer<'static> {
        &self.der
    }

    /// A root store holding only this certificate.
    pub fn root_store(&self) -> Result<RootCertStore, TlsError> {
        let mut roots = RootCertStore::empty();
        roots.add(self.der.clone())?;
        Ok(roots)
    }
}

/// The cluster certificate authority: certificate and private key, able to admit nodes.
pub struct ClusterCa {
    cert: CaCertificate,
    /// The CA rebuilt as an rcgen issuer (same name and key as `cert`).
    issuer: rcgen::Certificate,
    key: KeyPair,
}

impl std::fmt::Debug for ClusterCa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClusterCa").finish_non_exhaustive()
    }
}

fn ca_params() -> CertificateParams {
    let mut params = CertificateParams::default();
    let mut name = DistinguishedName::new();
    name.push(DnType::CommonName, CA_COMMON_NAME);
    params.distinguished_name = name;
    params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    params.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    params
}

fn cert_error(context: impl Into<String>) -> impl FnOnce(rcgen::Error) -> TlsError {
    let context = context.into();
    move |source| TlsError::Certificate { context, source }
}

impl ClusterCa {
    /// A new CA that lives only in memory, for local runs.
    pub fn ephemeral() -> Result<Self, TlsError> {
        let key = KeyPair::generate().map_err(cert_error("cannot generate the CA key"))?;
        let issuer = ca_params()
            .self_signed(&key)
            .map_err(cert_error("cannot sign the CA certificate"))?;
        let cert = CaCertificate {
            der: issuer.der().clone(),
        };
        Ok(Self { cert, issuer, key })
    }

    /// Creates a new CA and writes `dir/ca.pem` and `dir/ca.key` (mode 0600), creating `dir`
    /// if needed; refuses to overwrite an existing CA, whose loss would lock every node out.
    pub fn create(dir: &Path) -> Result<Self, TlsError> {
        let ca = Self::ephemeral()?;
        fs::create_dir_all(dir).map_err(|source| TlsError::Io {
            path: dir.to_path_buf(),
            error: source,
        })?;
        let key_path = dir.join(CA_KEY_FILE);
        let cert_path = dir.join(CA_CERT_FILE);
        if cert_path.exists() {
            return Err(TlsError::Exists { path: cert_path });
        }
        write_file(
            &key_path,
            ca.key.serialize_pem().as_bytes(),
            Mode::NewSecret,
        )?;
        write_file(&cert_path, ca.issuer.pem().as_bytes(), Mode::Public)?;
        Ok(ca)
    }

    /// Reads the CA written by [`ClusterCa::create`] from `dir`.
    pub fn load(dir: &Path) -> Result<Self, TlsError> {
        let cert = CaCertificate::load(dir)?;
        let key_path = dir.join(CA_KEY_FILE);
        let pem = read(&key_path)?;
        let pem = String::from_utf8(pem).map_err(|_| TlsError::Io {
            path: key_path.clone(),
            error: std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text"),
        })?;
        let key = KeyPair::from_pem(&pem).map_err(cert_error(format!(
            "{}: not a PEM private key",
            key_path.display()
        )))?;
        // Only the CA's name and key matter for signing: node certificates chain to the
        // original `ca.pem`, which is what peers trust.
        let issuer = ca_params()
            .self_signed(&key)
            .map_err(cert_error("cannot rebuild the CA issuer"))?;
        Ok(Self { cert, issuer, key })
    }

    /// The CA certificate, to hand to nodes as their trust anchor.
    pub fn certificate(&self) -> &CaCertificate {
        &self.cert
    }

    /// Issues a credential for node `name` (a DNS name or an IP address) in memory only.
    pub fn issue_ephemeral(&self, name: &str) -> Result<NodeCredential, TlsError> {
        Ok(self.sign_node(name)?.0)
    }

    /// Issues a credential for node `name` and writes it as `dir/NAME.pem` and `dir/NAME.key`
    /// (mode 0600), replacing any previous credential of that node.
    pub fn issue(&self, dir: &Path, name: &str) -> Result<NodeCredential, TlsError> {
        let (cred, cert_pem, key_pem) = self.sign_node(name)?;
        fs::create_dir_all(dir).map_err(|source| TlsError::Io {
            path: dir.to_path_buf(),
            error: source,
        })?;
        let (cert_path, key_path) = NodeCredential::paths(dir, name);
        write_file(&key_path, key_pem.as_bytes(), Mode::Secret)?;
        write_file(&cert_path, cert_pem.as_bytes(), Mode::Public)?;
        Ok(cred)
    }

    /// A new node key and certificate: the credential, the certificate PEM, the key PEM.
    fn sign_node(&self, name: &str) -> Result<(NodeCredential, String, String), TlsError> {
        let san = check_name(name)?;
        let mut params = CertificateParams::default();
        let mut dn = DistinguishedName::new();
        dn.push(DnType::CommonName, name);
        params.distinguished_name = dn;
        let mut sans = vec![san];
        let dns = |s: &str| {
            s.to_string()
                .try_into()
                .map(SanType::DnsName)
                .map_err(cert_error(format!("invalid name {s:?}")))
        };
        if name != "localhost" {
            sans.push(dns("localhost")?);
        }
        for ip in [
            IpAddr::V4(Ipv4Addr::LOCALHOST),
            IpAddr::V6(Ipv6Addr::LOCALHOST),
        ] {
            if !sans.contains(&SanType::IpAddress(ip)) {
                sans.push(SanType::IpAddress(ip));
            }
        }
        params.subject_alt_names = sans;
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        params.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        params.use_authority_key_identifier_extension = true;
        let key = KeyPair::generate().map_err(cert_error("cannot generate a node key"))?;
        let cert = params
            .signed_by(&key, &self.issuer, &self.key)
            .map_err(cert_error(format!("cannot sign the certificate of {name}")))?;
        let cred = NodeCredential {
            name: name.to_string(),
            chain: vec![cert.der().clone()],
            key: PrivateKeyDer::Pkcs8(key.serialize_der().into()),
        };
        Ok((cred, cert.pem(), key.serialize_pem()))
    }
}

/// A node's identity: its certificate (signed by the cluster CA) and private key.
pub struct NodeCredential {
    name: String,
    chain: Vec<CertificateDer<'static>>,
    key: PrivateKeyDer<'static>,
}

impl std::fmt::Debug for NodeCredential {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NodeCredential")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl Clone for NodeCredential {
    fn clone(&self) -> Self {
        Self {
            name: self.name.clone(),
            chain: self.chain.clone(),
            key: self.key.clone_key(),
        }
    }
}

impl NodeCredential {
    /// Reads the credential of node `name` from `dir/NAME.pem` and `dir/NAME.key`.
    pub fn load(dir: &Path, name: &str) -> Result<Self, TlsError> {
        check_name(name)?;
        let (cert_path, key_path) = Self::paths(dir, name);
        let cert_bytes = read(&cert_path)?;
        let chain = CertificateDer::pem_slice_iter(&cert_bytes)
            .collect::<Result<Vec<_>, _>>()
            .and_then(|chain| match chain.is_empty() {
                true => Err(rustls_pki_types::pem::Error::NoItemsFound),
                false => Ok(chain),
            })
            .map_err(|source| TlsError::Pem {
                path: cert_path.clone(),
                what: "certificate",
                error: source,
            })?;
        let key_bytes = read(&key_path)?;
        let key = PrivateKeyDer::from_pem_slice(&key_bytes).map_err(|source| TlsError::Pem {
            path: key_path.clone(),
            what: "private key",
            error: source,
        })?;
        Ok(Self {
            name: name.to_string(),
            chain,
            key,
        })
    }

    /// The certificate and key files of node `name` in `dir`.
    pub fn paths(dir: &Path, name: &str) -> (PathBuf, PathBuf) {
        (
            dir.join(format!("{name}.pem")),
            dir.join(format!("{name}.key")),
        )
    }

    /// The node name the certificate was issued for.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The certificate chain, leaf first.
    pub fn chain(&self) -> &[CertificateDer<'static>] {
        &self.chain
    }
}

/// Checks that `name` is a usable node name and returns its certificate name.
fn check_name(name: &str) -> Result<SanType, TlsError> {
    let invalid = |why| TlsError::InvalidName {
        name: name.to_string(),
        why,
    };
    if let Ok(ip) = name.parse::<IpAddr>() {
        return Ok(SanType::IpAddress(ip));
    }
    if name.is_empty() || name.len() > 253 {
        return Err(invalid("must be 1 to 253 characters long"));
    }
    if name == "ca" {
        return Err(invalid("\"ca\" is the cluster CA's own file name"));
    }
    if !name
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'.')
    {
        return Err(invalid(
            "only ASCII letters, digits, '-' and '.' are allowed",
        ));
    }
    if name.starts_with(['.', '-']) || name.ends_with(['.', '-']) || name.contains("..") {
        return Err(invalid(
            "must be a DNS name (no leading, trailing or double dots)",
        ));
    }
    name.to_string()
        .try_into()
        .map(SanType::DnsName)
        .map_err(|_| invalid("not a valid DNS name"))
}

fn read(path: &Path) -> Result<Vec<u8>, TlsError> {
    fs::read(path).map_err(|source| TlsError::Io {
        path: path.to_path_buf(),
        error: source,
    })
}

/// How a file is written.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// Readable by anyone; replaces an existing file.
    Public,
    /// Mode 0600 (on Unix); replaces an existing file.
    Secret,
    /// Mode 0600 (on Unix); fails with [`TlsError::Exists`] if the file exists.
    NewSecret,
}

/// Writes `bytes` to `path` as `mode` says.
fn write_file(path: &Path, bytes: &[u8], mode: Mode) -> Result<(), TlsError> {
    let io = |source| TlsError::Io {
        path: path.to_path_buf(),
        error: source,
    };
    let mut options = OpenOptions::new();
    options.write(true);
    if mode == Mode::NewSecret {
        options.create_new(true);
    } else {
        options.create(true).truncate(true);
    }
    #[cfg(unix)]
    if mode != Mode::Public {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let file = options.open(path).map_err(|source| match source.kind() {
        std::io::ErrorKind::AlreadyExists => TlsError::Exists {
            path: path.to_path_buf(),
        },
        _ => io(source),
    })?;
    #[cfg(unix)]
    if mode != Mode::Public {
        // `mode` only applies to new files: tighten a pre-existing one too.
        use std::os::unix::fs::PermissionsExt;
        file.set_permissions(fs::Permissions::from_mode(0o600))
            .map_err(io)?;
    }
    write_all(file, bytes).map_err(io)
}

fn write_all(mut file: fs::File, bytes: &[u8]) -> std::io::Result<()> {
    file.write_all(bytes)?;
    file.sync_all()
}

/// The crypto provider of every configuration: ring.
///
/// rustls 0.23.48 deprecates ring's provider because ring has no post-quantum key exchange;
/// the alternative, aws-lc-rs, needs cmake and nasm to build, which cluster nodes and CI
/// images do not all have. Classical X25519/ECDHE key exchange is kept until ring (or a
/// pure-Rust provider) offers a hybrid group.
#[allow(deprecated)]
pub fn provider() -> Arc<CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

/// A rustls server configuration for this node: TLS 1.3 only, ALPN [`ALPN`], and mutual
/// TLS: a client without a certificate chaining to `ca` is refused during the handshake.
pub fn server_config(
    cred: &NodeCredential,
    ca: &CaCertificate,
) -> Result<rustls::ServerConfig, TlsError> {
    let provider = provider();
    let verifier =
        WebPkiClientVerifier::builder_with_provider(Arc::new(ca.root_store()?), provider.clone())
            .build()?;
    let mut config = rustls::ServerConfig::builder_with_provider(provider)
        .with_protocol_versions(&[&rustls::version::TLS13])?
        .with_client_cert_verifier(verifier)
        .with_single_cert(cred.chain.clone(), cred.key.clone_key())?;
    config.alpn_protocols = vec![ALPN.to_vec()];
    Ok(config)
}

/// A rustls client configuration for this node: TLS 1.3 only, ALPN [`ALPN`], the server
/// verified against `ca` alone, and `cred` presented as the client certificate.
pub fn client_config(
    cred: &NodeCredential,
    ca: &CaCertificate,
) -> Result<rustls::ClientConfig, TlsError> {
    let mut config = rustls::ClientConfig::builder_with_provider(provider())
        .with_protocol_versions(&[&rustls::version::TLS13])?
        .with_root_certificates(ca.root_store()?)
        .with_client_auth_cert(cred.chain.clone(), cred.key.clone_key())?;
    config.alpn_protocols = vec![ALPN.to_vec()];
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_checked() {
        for bad in ["", "ca", "a/b", "-x", "x.", "a..b", "wörker", "a b"] {
            assert!(
                matches!(check_name(bad), Err(TlsError::InvalidName { .. })),
                "{bad:?} accepted"
            );
        }
        for good in [
            "worker-1",
            "node3.cluster.local",
            "10.0.0.7",
            "::1",
            "localhost",
        ] {
            assert!(check_name(good).is_ok(), "{good:?} refused");
        }
    }

    #[test]
    fn configs_build_from_an_ephemeral_ca() {
        let ca = ClusterCa::ephemeral().unwrap();
        let cred = ca.issue_ephemeral("worker-1").unwrap();
        let server = server_config(&cred, ca.certificate()).unwrap();
        let client = client_config(&cred, ca.certificate()).unwrap();
        assert_eq!(server.alpn_protocols, vec![ALPN.to_vec()]);
        assert_eq!(client.alpn_protocols, vec![ALPN.to_vec()]);
    }
}
