//! A minimal HTTP/1.1 client on `std::net::TcpStream`, for the study bench's scripted
//! participants: enough for the server's own JSON API (no TLS, no redirects, no `Expect`).

use anyhow::{bail, Context, Result};
use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// How long the server may take to answer one request before the bench gives up on it: far
/// more than any request takes (the API never waits for a learner).
const RESPONSE_TIMEOUT: Duration = Duration::from_secs(60);

/// A response: its status code and its body as text.
#[derive(Debug, PartialEq, Eq)]
pub(super) struct Response {
    pub(super) status: u16,
    pub(super) body: String,
}

/// One participant's client: polls reuse a kept-alive connection, as a browser's do (a new
/// connection for every poll of twenty pollers would leave thousands of loopback sockets in
/// TIME_WAIT), while each POST has a connection of its own.
pub(super) struct Client {
    addr: SocketAddr,
    /// The `Host` header: the address the server printed, which its Host check accepts.
    host: String,
    kept: Option<BufReader<TcpStream>>,
}

impl Client {
    /// A client of the server at `addr`; it connects on the first request.
    pub(super) fn new(addr: SocketAddr) -> Self {
        Client {
            addr,
            host: addr.to_string(),
            kept: None,
        }
    }

    /// `GET path` on the kept-alive connection, or on a new one if the server had closed it
    /// (sending a GET twice changes nothing).
    pub(super) fn get(&mut self, path: &str) -> Result<Response> {
        let request = self.request("GET", path, None);
        if let Some(stream) = self.kept.as_mut() {
            if let Ok((response, keep)) = exchange(stream, &request) {
                if !keep {
                    self.kept = None;
                }
                return Ok(response);
            }
            self.kept = None;
        }
        let mut stream = self.connect()?;
        let (response, keep) =
            exchange(&mut stream, &request).with_context(|| format!("GET {path}"))?;
        if keep {
            self.kept = Some(stream);
        }
        Ok(response)
    }

    /// `POST path` with a JSON body, on a connection of its own: a POST must never be sent
    /// twice, and a fresh connection cannot have been closed by the server as idle.
    pub(super) fn post(&self, path: &str, body: &str) -> Result<Response> {
        let request = self.request("POST", path, Some(body));
        let mut stream = self.connect()?;
        let (response, _) =
            exchange(&mut stream, &request).with_context(|| format!("POST {path}"))?;
        Ok(response)
    }

    fn request(&self, method: &str, path: &str, body: Option<&str>) -> Vec<u8> {
        let mut text = format!("{method} {path} HTTP/1.1\r\nHost: {}\r\n", self.host);
        if let Some(body) = body {
            text.push_str(&format!(
                "Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
                body.len()
            ));
        } else {
            text.push_str("\r\n");
        }
        text.into_bytes()
    }

    fn connect(&self) -> Result<BufReader<TcpStream>> {
        let stream = TcpStream::connect(self.addr)
            .with_context(|| format!("cannot connect to {}", self.addr))?;
        // Each request is one write: Nagle's algorithm would only delay it.
        stream.set_nodelay(true).context("TCP_NODELAY")?;
        stream
            .set_read_timeout(Some(RESPONSE_TIMEOUT))
            .context("a read timeout")?;
        Ok(BufReader::new(stream))
    }
}

/// Sends `request` and reads its response; also whether the connection stays open.
fn exchange(stream: &mut BufReader<TcpStream>, request: &[u8]) -> Result<(Response, bool)> {
    let socket = stream.get_mut();
    socket
        .write_all(request)
        .context("cannot send the request")?;
    socket.flush().context("cannot send the request")?;
    read_response(stream)
}

/// One response from `reader`: the status line, the headers, and a body of `Content-Length`
/// bytes, in chunks, or up to the end of the connection. Also whether the connection stays
/// open after it.
fn read_response(reader: &mut impl BufRead) -> Result<(Response, bool)> {
    let status_line = read_line(reader)?;
    let mut parts = status_line.splitn(3, ' ');
    let version = parts.next().unwrap_or("");
    if !version.starts_with("HTTP/1.") {
        bail!("not an HTTP/1.x response: {status_line:?}");
    }
    let status: u16 = parts
        .next()
        .and_then(|code| code.parse().ok())
        .with_context(|| format!("no status code in {status_line:?}"))?;
    // HTTP/1.0 closes unless told otherwise; HTTP/1.1 keeps the connection unless told so.
    let mut keep = version != "HTTP/1.0";
    let (mut length, mut chunked) = (None, false);
    loop {
        let line = read_line(reader)?;
        if line.is_empty() {
            break;
        }
        let (name, value) = line
            .split_once(':')
            .with_context(|| format!("a malformed header line {line:?}"))?;
        let value = value.trim();
        match name.trim().to_ascii_lowercase().as_str() {
            "content-length" => {
                let n: usize = value
                    .parse()
                    .with_context(|| format!("Content-Length {value:?}"))?;
                length = Some(n);
            }
            "transfer-encoding" => chunked = value.to_ascii_lowercase().contains("chunked"),
            "connection" => match value.to_ascii_lowercase().as_str() {
                "close" => keep = false,
                "keep-alive" => keep = true,
                _ => {}
            },
            _ => {}
        }
    }
    let body = if chunked {
        read_chunked(reader)?
    } else if let Some(n) = length {
        let mut body = vec![0; n];
        reader
            .read_exact(&mut body)
            .context("the connection closed inside the body")?;
        body
    } else {
        // Neither length nor chunks: the body ends with the connection.
        keep = false;
        let mut body = Vec::new();
        reader.read_to_end(&mut body).context("reading the body")?;
        body
    };
    let body = String::from_utf8(body).context("the body is not UTF-8")?;
    Ok((Response { status, body }, keep))
}

/// A chunked body: chunks of a hexadecimal size, a zero-size one, then trailers to skip.
fn read_chunked(reader: &mut impl BufRead) -> Result<Vec<u8>> {
    let mut body = Vec::new();
    loop {
        let line = read_line(reader)?;
        let size = line.split(';').next().unwrap_or("").trim();
        let size = usize::from_str_radix(size, 16)
            .with_context(|| format!("a malformed chunk size {line:?}"))?;
        if size == 0 {
            while !read_line(reader)?.is_empty() {}
            return Ok(body);
        }
        let start = body.len();
        body.resize(start + size, 0);
        reader
            .read_exact(&mut body[start..])
            .context("the connection closed inside a chunk")?;
        if !read_line(reader)?.is_empty() {
            bail!("a chunk longer than its size");
        }
    }
}

/// A line without its CRLF; the end of the connection is an error (a response was due).
fn read_line(reader: &mut impl BufRead) -> Result<String> {
    let mut line = String::new();
    let read = reader
        .read_line(&mut line)
        .context("reading the response")?;
    if read == 0 {
        bail!("the server closed the connection");
    }
    Ok(line.trim_end_matches(['\r', '\n']).to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn parsed(raw: &str) -> Result<(Response, bool)> {
        read_response(&mut Cursor::new(raw.as_bytes().to_vec()))
    }

    #[test]
    fn bodies_by_length_by_chunks_and_to_the_end() {
        let (response, keep) =
            parsed("HTTP/1.1 200 OK\r\ncontent-length: 11\r\n\r\n{\"ok\":true}").expect("parsed");
        assert_eq!(
            (response.status, response.body.as_str(), keep),
            (200, "{\"ok\":true}", true)
        );
        let (response, keep) = parsed(
            "HTTP/1.1 409 Conflict\r\nTransfer-Encoding: chunked\r\n\r\n4\r\n{\"a\"\r\n3;x=1\r\n:1}\r\n0\r\n\r\n",
        )
        .expect("parsed");
        assert_eq!(
            (response.status, response.body.as_str(), keep),
            (409, "{\"a\":1}", true)
        );
        let (response, keep) =
            parsed("HTTP/1.1 200 OK\r\nConnection: close\r\n\r\nrest").expect("parsed");
        assert_eq!((response.body.as_str(), keep), ("rest", false));
    }

    #[test]
    fn broken_responses_are_errors() {
        assert!(parsed("").is_err());
        assert!(parsed("SMTP 220 hello\r\n\r\n").is_err());
        assert!(parsed("HTTP/1.1 200 OK\r\ncontent-length: 10\r\n\r\nshort").is_err());
        assert!(parsed("HTTP/1.1 200 OK\r\nno colon\r\n\r\n").is_err());
    }
}
