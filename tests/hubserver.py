"""A small stand-in for the Hugging Face Hub's HTTP API, on 127.0.0.1, for tests without internet.

It serves only what `huggingface_hub` calls for studkit's publish and download, with the JSON
and headers the client reads (checked against the installed client's source): whoami, repository
create and info, preupload, the LFS batch API with the basic transfer (Parquet files are LFS, as
on the Hub), NDJSON commits (with `create_pr`), refs, tags, tree listing, paths-info, and file
resolve with `X-Repo-Commit`, `ETag`, `X-Linked-Etag` and `X-Linked-Size`, and with `Range:
bytes=a-b` (206 and `Content-Range`, as the Hub's storage answers, which `HfFileSystem`'s ranged
reads need; `reads` records each GET of a file with its range). Dataset repositories only. Git
object ids are sha1 of the content as git computes them; commit ids are made up from the tree
and parent. `tamper()` changes a stored file's bytes behind the metadata's back.
"""

from __future__ import annotations

import base64
import hashlib
import importlib
import json
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

yaml: Any = importlib.import_module("yaml")  # PyYAML comes with `datasets`; no stubs needed

LFS_SUFFIXES = (".parquet",)
GITATTRIBUTES = b"*.parquet filter=lfs diff=lfs merge=lfs -text\n"


SIZE_CATEGORIES = {"n<1K", "1K<n<10K", "10K<n<100K", "100K<n<1M", "1M<n<10M", "n>10M"}


def card_errors(content: str) -> list[str]:
    """The Hub's checks of a dataset card's front matter that studkit's card relies on."""
    if not content.startswith("---\n"):
        return ["no YAML front matter"]
    front = yaml.safe_load(content[4:].split("\n---\n", 1)[0])
    if not isinstance(front, dict):
        return ["front matter is not a mapping"]
    errors = []
    if not isinstance(front.get("license"), str):
        errors.append('"license" must be a string')
    for key in ("task_categories", "tags", "size_categories"):
        value = front.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            errors.append(f'"{key}" must be a list of strings')
    if not set(front.get("size_categories", [])) <= SIZE_CATEGORIES:
        errors.append('"size_categories" has an unknown value')
    for config in front.get("configs", []):
        if "config_name" not in config or not isinstance(config.get("data_files"), list):
            errors.append('"configs" entries need config_name and data_files')
    info = front.get("dataset_info", {})
    if not isinstance(info, dict) or not isinstance(info.get("features", []), list):
        errors.append('"dataset_info.features" must be a list')
    return errors


def git_oid(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data, usedforsecurity=False).hexdigest()


@dataclass
class Repo:
    repo_id: str
    private: bool
    commits: dict[str, dict[str, bytes]] = field(default_factory=dict)
    branches: dict[str, str] = field(default_factory=dict)
    tags: dict[str, str] = field(default_factory=dict)
    prs: int = 0

    def commit(self, files: dict[str, bytes], parent: str | None) -> str:
        digest = hashlib.sha1(usedforsecurity=False)
        digest.update((parent or "").encode())
        for path in sorted(files):
            digest.update(f"{path}\0{git_oid(files[path])}\n".encode())
        sha = digest.hexdigest()
        self.commits[sha] = dict(files)
        return sha

    def resolve(self, revision: str) -> str | None:
        rev = unquote(revision)
        if rev in self.branches:
            return self.branches[rev]
        if rev in self.tags:
            return self.tags[rev]
        return rev if rev in self.commits else None


class HubError(Exception):
    def __init__(self, status: int, message: str, code: str | None = None) -> None:
        super().__init__(message)
        self.status, self.message, self.code = status, message, code


class FakeHub:
    """The server state, shared by the handler threads."""

    def __init__(self, tokens: set[str]) -> None:
        self.tokens = tokens
        self.repos: dict[str, Repo] = {}
        self.lfs: dict[str, bytes] = {}
        self.lock = threading.Lock()
        self.calls: list[tuple[str, str]] = []
        self.validated: list[str] = []
        self.tampered: tuple[str, str, bytes] | None = None
        self.drop: set[str] = set()
        """Paths a commit silently loses (a broken server), to test verification."""
        self.reads: list[tuple[str, str, int, int]] = []
        """(repo id, path, first byte, bytes sent) of every file GET through resolve."""
        self.base = ""

    def tamper(self, repo_id: str, path: str, data: bytes) -> None:
        """Serve other bytes for a file from now on, leaving its listed size and hashes alone."""
        self.tampered = (repo_id, path, data)

    def served(self, repo_id: str, path: str, data: bytes) -> bytes:
        t = self.tampered
        return t[2] if t is not None and t[:2] == (repo_id, path) else data


class Handler(BaseHTTPRequestHandler):
    server: Server
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:  # quiet
        pass

    # ------------------------------------------------------------------ plumbing

    @property
    def hub(self) -> FakeHub:
        return self.server.hub

    def _body(self) -> bytes:
        if self.headers.get("Transfer-Encoding", "").lower() == "chunked":
            out = b""
            while True:
                size = int(self.rfile.readline().strip().split(b";")[0], 16)
                if size == 0:
                    self.rfile.readline()
                    return out
                out += self.rfile.read(size)
                self.rfile.readline()
        return self.rfile.read(int(self.headers.get("Content-Length") or 0))

    def _send(self, status: int, body: bytes = b"", headers: dict[str, str] | None = None) -> None:
        self.send_response(status)
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, data: Any, headers: dict[str, str] | None = None) -> None:
        body = json.dumps(data).encode()
        self._send(status, body, {"Content-Type": "application/json", **(headers or {})})

    def _token(self) -> str | None:
        auth = self.headers.get("Authorization", "")
        return auth.removeprefix("Bearer ") if auth.startswith("Bearer ") else None

    def _authorised(self) -> None:
        if self._token() not in self.hub.tokens:
            raise HubError(401, "Invalid credentials in Authorization header")

    def _repo(self, repo_id: str, *, write: bool = False) -> Repo:
        repo = self.hub.repos.get(repo_id)
        if write:
            self._authorised()
        if repo is None or (repo.private and self._token() not in self.hub.tokens):
            raise HubError(404, f"Repository {repo_id} not found", "RepoNotFound")
        return repo

    def _commit(self, repo: Repo, revision: str) -> str:
        sha = repo.resolve(revision)
        if sha is None:
            raise HubError(404, f"Invalid rev id: {unquote(revision)}", "RevisionNotFound")
        return sha

    def _dispatch(self) -> None:
        url = urlsplit(self.path)
        query = parse_qs(url.query)
        parts = [unquote(p) for p in url.path.strip("/").split("/")]
        self.hub.calls.append((self.command, url.path))
        with self.hub.lock:
            self._route(parts, query)

    def _route(self, parts: list[str], query: dict[str, list[str]]) -> None:
        m = self.command
        if parts[:2] == ["api", "whoami-v2"]:
            self._authorised()
            self._json(200, {"type": "user", "name": "tester", "orgs": [], "auth": {}})
        elif parts[:2] == ["api", "validate-yaml"] and m == "POST":
            payload = json.loads(self._body())
            errors = card_errors(payload["content"])
            self.hub.validated.append(payload["content"])
            status = 400 if errors else 200
            self._json(status, {"errors": [{"message": e} for e in errors], "warnings": []})
        elif parts[:3] == ["api", "repos", "create"] and m == "POST":
            self._create(json.loads(self._body()))
        elif parts[:2] == ["api", "datasets"] and len(parts) >= 4:
            self._api(f"{parts[2]}/{parts[3]}", parts[4:], query)
        elif parts[0] == "datasets" and len(parts) >= 3 and parts[2].endswith(".git"):
            self._lfs_batch(f"{parts[1]}/{parts[2].removesuffix('.git')}")
        elif parts[0] == "lfs-upload" and m == "PUT":
            self._lfs_put(parts[1])
        elif parts[0] == "datasets" and len(parts) >= 6 and parts[3] == "resolve":
            self._resolve(f"{parts[1]}/{parts[2]}", parts[4], "/".join(parts[5:]))
        else:
            raise HubError(404, f"no route {m} {self.path}")

    def _handle(self) -> None:
        try:
            self._dispatch()
        except HubError as err:
            headers = {"X-Error-Code": err.code} if err.code else {}
            self._json(
                err.status, {"error": err.message}, {"X-Error-Message": err.message, **headers}
            )

    def do_GET(self) -> None:
        self._handle()

    def do_HEAD(self) -> None:
        self._handle()

    def do_POST(self) -> None:
        self._handle()

    def do_PUT(self) -> None:
        self._handle()

    def do_DELETE(self) -> None:
        self._handle()

    # ------------------------------------------------------------------ endpoints

    def _create(self, payload: dict[str, Any]) -> None:
        self._authorised()
        repo_id = f"{payload.get('organization')}/{payload['name']}"
        url = f"{self.hub.base}/datasets/{repo_id}"
        if repo_id in self.hub.repos:
            self._json(409, {"error": "You already created this dataset repo", "url": url})
            return
        repo = Repo(repo_id, private=payload.get("visibility") == "private")
        repo.branches["main"] = repo.commit({".gitattributes": GITATTRIBUTES}, None)
        self.hub.repos[repo_id] = repo
        self._json(200, {"url": url, "name": repo_id})

    def _api(self, repo_id: str, rest: list[str], query: dict[str, list[str]]) -> None:
        m = self.command
        head = rest[0] if rest else ""
        if not rest or head == "revision":
            repo = self._repo(repo_id)
            sha = self._commit(repo, rest[1] if rest else "main")
            siblings = [{"rfilename": p} for p in sorted(repo.commits[sha])]
            info = {"id": repo_id, "sha": sha, "private": repo.private, "siblings": siblings}
            self._json(200, {**info, "tags": [], "downloads": 0, "likes": 0})
        elif head == "preupload" and m == "POST":
            self._repo(repo_id, write=True)
            files = json.loads(self._body())["files"]
            modes = [
                {
                    "path": f["path"],
                    "uploadMode": "lfs" if f["path"].endswith(LFS_SUFFIXES) else "regular",
                    "shouldIgnore": False,
                }
                for f in files
            ]
            self._json(200, {"files": modes})
        elif head == "commit" and m == "POST":
            self._commit_ndjson(self._repo(repo_id, write=True), rest[1], query)
        elif head == "tag" and m == "POST":
            repo = self._repo(repo_id, write=True)
            sha = self._commit(repo, rest[1])
            tag = json.loads(self._body())["tag"]
            if tag in repo.tags:
                raise HubError(409, f"Tag {tag} already exists")
            repo.tags[tag] = sha
            self._json(200, {})
        elif head == "tag" and m == "DELETE":
            repo = self._repo(repo_id, write=True)
            repo.tags.pop(rest[1], None)
            self._json(200, {})
        elif head == "refs":
            repo = self._repo(repo_id)

            def ref(kind: str, name: str, sha: str) -> dict[str, str]:
                return {"name": name, "ref": f"refs/{kind}/{name}", "targetCommit": sha}

            branches = [ref("heads", n, s) for n, s in repo.branches.items()]
            tags = [ref("tags", n, s) for n, s in repo.tags.items()]
            self._json(
                200, {"branches": branches, "tags": tags, "converts": [], "pullRequests": []}
            )
        elif head == "tree":
            repo = self._repo(repo_id)
            files = repo.commits[self._commit(repo, rest[1])]
            prefix = "/".join(rest[2:])
            recursive = query.get("recursive", ["False"])[0].lower() == "true"
            self._json(200, self._tree(files, prefix, recursive=recursive))
        elif head == "paths-info" and m == "POST":
            repo = self._repo(repo_id)
            files = repo.commits[self._commit(repo, rest[1])]
            form = parse_qs(self._body().decode())
            self._json(200, [self._entry(p, files[p]) for p in form.get("paths", []) if p in files])
        else:
            raise HubError(404, f"no route {m} {self.path}")

    @staticmethod
    def _entry(path: str, data: bytes) -> dict[str, Any]:
        entry: dict[str, Any] = {"type": "file", "path": path, "size": len(data)}
        if path.endswith(LFS_SUFFIXES):
            sha = hashlib.sha256(data).hexdigest()
            pointer = (
                f"version https://git-lfs.github.com/spec/v1\noid sha256:{sha}\nsize {len(data)}\n"
            )
            entry["oid"] = git_oid(pointer.encode())
            entry["lfs"] = {"oid": sha, "size": len(data), "pointerSize": len(pointer)}
        else:
            entry["oid"] = git_oid(data)
        return entry

    def _tree(self, files: dict[str, bytes], prefix: str, *, recursive: bool) -> list[Any]:
        base = f"{prefix}/" if prefix else ""
        out: list[Any] = []
        folders: set[str] = set()
        for path in sorted(files):
            if not path.startswith(base):
                continue
            rest = path[len(base) :].split("/")
            for depth in range(1, len(rest)):
                folder = base + "/".join(rest[:depth])
                if (recursive or depth == 1) and folder not in folders:
                    folders.add(folder)
                    out.append(
                        {
                            "type": "directory",
                            "path": folder,
                            "oid": git_oid(folder.encode()),
                            "size": 0,
                        }
                    )
            if recursive or len(rest) == 1:
                out.append(self._entry(path, files[path]))
        return out

    def _commit_ndjson(self, repo: Repo, revision: str, query: dict[str, list[str]]) -> None:
        rev = unquote(revision)
        if rev not in repo.branches and not rev.startswith("refs/pr/"):
            raise HubError(404, f"Invalid rev id: {rev}", "RevisionNotFound")
        parent = repo.resolve(rev)
        assert parent is not None
        files = dict(repo.commits[parent])
        for line in self._body().splitlines():
            item = json.loads(line)
            value = item["value"]
            if item["key"] == "file":
                files[value["path"]] = base64.b64decode(value["content"])
            elif item["key"] == "lfsFile":
                if value["oid"] not in self.hub.lfs:
                    raise HubError(400, f"LFS object {value['oid']} was never uploaded")
                files[value["path"]] = self.hub.lfs[value["oid"]]
            elif item["key"] in ("deletedFile", "deletedFolder"):
                files = {p: d for p, d in files.items() if not p.startswith(value["path"])}
        files = {p: d for p, d in files.items() if p not in self.hub.drop}
        sha = repo.commit(files, parent)
        pr_url = None
        if query.get("create_pr", ["0"])[0] == "1":
            repo.prs += 1
            repo.branches[f"refs/pr/{repo.prs}"] = sha
            pr_url = f"{self.hub.base}/datasets/{repo.repo_id}/discussions/{repo.prs}"
        else:
            repo.branches[rev] = sha
        url = f"{self.hub.base}/datasets/{repo.repo_id}/commit/{sha}"
        self._json(200, {"commitUrl": url, "commitOid": sha, "pullRequestUrl": pr_url})

    def _lfs_batch(self, repo_id: str) -> None:
        self._repo(repo_id, write=True)
        payload = json.loads(self._body())
        objects = []
        for obj in payload["objects"]:
            entry: dict[str, Any] = {"oid": obj["oid"], "size": obj["size"], "authenticated": True}
            if obj["oid"] not in self.hub.lfs:
                href = f"{self.hub.base}/lfs-upload/{obj['oid']}"
                entry["actions"] = {"upload": {"href": href, "header": {}}}
            objects.append(entry)
        self._json(200, {"transfer": "basic", "objects": objects})

    def _lfs_put(self, oid: str) -> None:
        data = self._body()
        if hashlib.sha256(data).hexdigest() != oid:
            raise HubError(400, "sha256 of the uploaded content does not match its oid")
        self.hub.lfs[oid] = data
        self._send(200)

    def _resolve(self, repo_id: str, revision: str, path: str) -> None:
        repo = self._repo(repo_id)
        sha = self._commit(repo, revision)
        files = repo.commits[sha]
        if path not in files:
            raise HubError(404, f"Entry not found: {path}", "EntryNotFound")
        entry = self._entry(path, files[path])
        headers = {"X-Repo-Commit": sha, "ETag": f'"{entry["oid"]}"', "Accept-Ranges": "bytes"}
        if "lfs" in entry:
            headers["X-Linked-Etag"] = f'"{entry["lfs"]["oid"]}"'
            headers["X-Linked-Size"] = str(entry["size"])
        data = self.hub.served(repo_id, path, files[path])
        status, first, body = 200, 0, data
        wanted = self.headers.get("Range")
        if wanted:
            first, last = _byte_range(wanted, len(data))
            if first >= len(data):
                raise HubError(416, f"Range {wanted} not satisfiable")
            status, body = 206, data[first : last + 1]
            headers["Content-Range"] = f"bytes {first}-{first + len(body) - 1}/{len(data)}"
        if self.command == "GET":
            self.hub.reads.append((repo_id, path, first, len(body)))
        self._send(status, body, headers)


def _byte_range(header: str, size: int) -> tuple[int, int]:
    """(first, last) byte of `Range: bytes=a-b`, `bytes=a-` or `bytes=-n` (one range only)."""
    spec = header.strip().removeprefix("bytes=").split(",")[0].strip()
    start, _, end = spec.partition("-")
    if not start:
        n = int(end)
        return max(0, size - n), size - 1
    return int(start), min(int(end), size - 1) if end else size - 1


class Server(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, hub: FakeHub) -> None:
        super().__init__(("127.0.0.1", 0), Handler)
        self.hub = hub
        hub.base = f"http://127.0.0.1:{self.server_address[1]}"


def start(tokens: set[str]) -> tuple[Server, FakeHub]:
    """Serve a fresh FakeHub on a free port in a daemon thread."""
    hub = FakeHub(tokens)
    server = Server(hub)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, hub


@contextmanager
def running(tokens: set[str]) -> Iterator[FakeHub]:
    """A FakeHub served (as :func:`start` does) for the length of the block."""
    server, hub = start(tokens)
    try:
        yield hub
    finally:
        server.shutdown()
        server.server_close()
