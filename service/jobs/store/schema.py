"""The job state's tables, made when missing: one set of statements, run at every open.

The tables are written once, in types both backends read alike (``BIGINT``, ``DOUBLE
PRECISION``, ``TEXT``). What differs is how the running total of stored bytes is kept (each
backend's triggers) and the ``rowid`` that orders a batch's jobs (SQLite has one of its own).
"""

from __future__ import annotations

__all__ = ["SCHEMA_VERSION", "statements"]

SCHEMA_VERSION = 6

_TABLES = """CREATE TABLE IF NOT EXISTS batches (
    id TEXT PRIMARY KEY,
    idempotency_key TEXT UNIQUE,
    request TEXT NOT NULL,
    request_sha256 TEXT NOT NULL,
    created_at TEXT NOT NULL,
    owner TEXT NOT NULL DEFAULT 'anonymous'
);
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,{rowid}
    kind TEXT NOT NULL,
    status TEXT NOT NULL,
    cancel_requested BIGINT NOT NULL DEFAULT 0,
    scene TEXT NOT NULL,
    priority BIGINT NOT NULL,
    request TEXT NOT NULL,
    request_sha256 TEXT NOT NULL,
    idempotency_key TEXT UNIQUE,
    prepared BIGINT NOT NULL DEFAULT 0,
    frames_total BIGINT NOT NULL DEFAULT 0,
    frames_done BIGINT NOT NULL DEFAULT 0,
    activity TEXT NOT NULL DEFAULT '',
    error TEXT,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    finished_at TEXT,
    batch_id TEXT REFERENCES batches(id),
    owner TEXT NOT NULL DEFAULT 'anonymous',
    frames_asked BIGINT NOT NULL DEFAULT 0,
    -- The last event's number: taken with the job's row lock, so that two nodes writing
    -- events for one job never number two alike.
    event_seq BIGINT NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_queue ON jobs (status, priority DESC, created_at);
CREATE INDEX IF NOT EXISTS jobs_finished ON jobs (finished_at);
CREATE INDEX IF NOT EXISTS jobs_batch ON jobs (batch_id);
CREATE INDEX IF NOT EXISTS jobs_owner ON jobs (owner, status);
CREATE INDEX IF NOT EXISTS jobs_owner_created ON jobs (owner, created_at);
CREATE INDEX IF NOT EXISTS jobs_owner_updated ON jobs (owner, updated_at);
CREATE TABLE IF NOT EXISTS frames (
    job_id TEXT NOT NULL REFERENCES jobs(id),
    idx BIGINT NOT NULL,
    status TEXT NOT NULL,
    attempts BIGINT NOT NULL DEFAULT 0,
    exr TEXT,
    png TEXT,
    thumb TEXT,
    error TEXT,
    spp BIGINT,
    noise DOUBLE PRECISION,
    version TEXT,
    PRIMARY KEY (job_id, idx)
);
CREATE INDEX IF NOT EXISTS frames_exr ON frames (exr);
CREATE INDEX IF NOT EXISTS frames_png ON frames (png);
CREATE INDEX IF NOT EXISTS frames_thumb ON frames (thumb);
CREATE TABLE IF NOT EXISTS artifacts (
    digest TEXT PRIMARY KEY,
    bytes BIGINT NOT NULL
);
-- The store's size as a running total: a submission reads it, and a SUM would grow with it.
CREATE TABLE IF NOT EXISTS totals (
    id BIGINT PRIMARY KEY CHECK (id = 0),
    stored_bytes BIGINT NOT NULL
);
INSERT INTO totals (id, stored_bytes) SELECT 0, COALESCE(SUM(bytes), 0) FROM artifacts
    WHERE true ON CONFLICT DO NOTHING;
-- Uploaded models, one row per owner: the same bytes from two owners are one package.
CREATE TABLE IF NOT EXISTS assets (
    id TEXT NOT NULL,
    owner TEXT NOT NULL,
    name TEXT NOT NULL,
    document TEXT NOT NULL,
    created_at TEXT NOT NULL,
    PRIMARY KEY (owner, id)
);
CREATE INDEX IF NOT EXISTS assets_id ON assets (id);
-- A package whose last owner deleted it, while its files are being removed: no owner may
-- claim it until they are gone.
CREATE TABLE IF NOT EXISTS assets_removing (id TEXT PRIMARY KEY);
-- Bytes the store holds beside the frames, counted in the running total with them: each
-- job's own files (its USD, previews, comparison sheet, dataset) and each asset package
-- (once, however many owners hold it).
CREATE TABLE IF NOT EXISTS job_files (job_id TEXT PRIMARY KEY, bytes BIGINT NOT NULL);
CREATE TABLE IF NOT EXISTS asset_packages (id TEXT PRIMARY KEY, bytes BIGINT NOT NULL);
CREATE TABLE IF NOT EXISTS events (
    job_id TEXT NOT NULL REFERENCES jobs(id),
    seq BIGINT NOT NULL,
    type TEXT NOT NULL,
    data TEXT NOT NULL,
    PRIMARY KEY (job_id, seq)
);
-- Which node runs the jobs: the holder of a lease it renews (service.jobs.leader).
CREATE TABLE IF NOT EXISTS leases (
    name TEXT PRIMARY KEY,
    holder TEXT NOT NULL,
    expires_at DOUBLE PRECISION NOT NULL,
    term BIGINT NOT NULL
)"""

_SQLITE_COUNTING = [
    """CREATE TRIGGER IF NOT EXISTS artifact_stored AFTER INSERT ON artifacts
    BEGIN UPDATE totals SET stored_bytes = stored_bytes + NEW.bytes; END""",
    """CREATE TRIGGER IF NOT EXISTS artifact_removed AFTER DELETE ON artifacts
    BEGIN UPDATE totals SET stored_bytes = stored_bytes - OLD.bytes; END""",
    """CREATE TRIGGER IF NOT EXISTS job_files_added AFTER INSERT ON job_files
    BEGIN UPDATE totals SET stored_bytes = stored_bytes + NEW.bytes; END""",
    """CREATE TRIGGER IF NOT EXISTS job_files_changed AFTER UPDATE ON job_files
    BEGIN UPDATE totals SET stored_bytes = stored_bytes + NEW.bytes - OLD.bytes; END""",
    """CREATE TRIGGER IF NOT EXISTS job_files_removed AFTER DELETE ON job_files
    BEGIN UPDATE totals SET stored_bytes = stored_bytes - OLD.bytes; END""",
    """CREATE TRIGGER IF NOT EXISTS asset_package_added AFTER INSERT ON asset_packages
    BEGIN UPDATE totals SET stored_bytes = stored_bytes + NEW.bytes; END""",
    """CREATE TRIGGER IF NOT EXISTS asset_package_removed AFTER DELETE ON asset_packages
    BEGIN UPDATE totals SET stored_bytes = stored_bytes - OLD.bytes; END""",
    # Packages recorded before they were counted are counted once, when this runs first.
    """INSERT OR IGNORE INTO asset_packages
    SELECT id, MAX(json_extract(document, '$.bytes')) FROM assets GROUP BY id""",
]

_POSTGRES_COUNTING = [
    """CREATE OR REPLACE FUNCTION count_stored_bytes() RETURNS trigger AS $$
BEGIN
    IF TG_OP = 'INSERT' THEN
        UPDATE totals SET stored_bytes = stored_bytes + NEW.bytes;
    ELSIF TG_OP = 'UPDATE' THEN
        UPDATE totals SET stored_bytes = stored_bytes + NEW.bytes - OLD.bytes;
    ELSE
        UPDATE totals SET stored_bytes = stored_bytes - OLD.bytes;
    END IF;
    RETURN NULL;
END $$ LANGUAGE plpgsql""",
    *(
        f"""CREATE OR REPLACE TRIGGER {table}_counted
    AFTER INSERT OR UPDATE OR DELETE ON {table}
    FOR EACH ROW EXECUTE FUNCTION count_stored_bytes()"""
        for table in ("artifacts", "job_files", "asset_packages")
    ),
]


def statements(dialect: str) -> list[str]:
    """The statements that make the current schema where it is missing, for ``dialect``
    (``"sqlite"`` or ``"postgresql"``)."""
    postgres = dialect == "postgresql"
    tables = _TABLES.format(rowid="\n    rowid BIGSERIAL," if postgres else "")
    return [*tables.split(";\n"), *(_POSTGRES_COUNTING if postgres else _SQLITE_COUNTING)]
