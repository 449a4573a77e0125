#include "mapstore/sqlite.hpp"

#include <sqlite3.h>

#include <cctype>
#include <cstdio>
#include <filesystem>

#include "pipeline/error.hpp"

namespace semmap::sql {
namespace {

ErrorKind kindOf(int rc) {
  switch (rc & 0xFF) {
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
    case SQLITE_FORMAT: return ErrorKind::kCorrupt;
    case SQLITE_CONSTRAINT: return ErrorKind::kConflict;
    case SQLITE_CANTOPEN: return ErrorKind::kNotFound;
    case SQLITE_FULL:
    case SQLITE_IOERR:
    case SQLITE_READONLY:
    case SQLITE_PERM:
    case SQLITE_BUSY:
    case SQLITE_LOCKED: return ErrorKind::kIo;
    default: return ErrorKind::kInternal;
  }
}

}  // namespace

Statement::Statement(Database& db, const std::string& sql) : db_(db) {
  const int rc = sqlite3_prepare_v3(db.handle(), sql.c_str(), static_cast<int>(sql.size()), SQLITE_PREPARE_PERSISTENT,
                                    &stmt_, nullptr);
  if (rc != SQLITE_OK) db.fail(rc, "prepare");
}

Statement::~Statement() { sqlite3_finalize(stmt_); }

Query::Query(Database& db, const std::string& sql) : st_(db.statement(sql)) {
  sqlite3_reset(st_.handle());
  sqlite3_clear_bindings(st_.handle());
}

Query::~Query() {
  sqlite3_reset(st_.handle());
  sqlite3_clear_bindings(st_.handle());
}

Query& Query::bind(int i, std::int64_t v) {
  const int rc = sqlite3_bind_int64(st_.handle(), i, v);
  if (rc != SQLITE_OK) st_.db().fail(rc, "bind");
  return *this;
}

Query& Query::bind(int i, double v) {
  const int rc = sqlite3_bind_double(st_.handle(), i, v);
  if (rc != SQLITE_OK) st_.db().fail(rc, "bind");
  return *this;
}

Query& Query::bind(int i, const std::string& v) {
  const int rc = sqlite3_bind_text(st_.handle(), i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
  if (rc != SQLITE_OK) st_.db().fail(rc, "bind");
  return *this;
}

Query& Query::bindBlob(int i, std::span<const std::uint8_t> v) {
  // A zero-length blob must still be a blob, not NULL.
  static const std::uint8_t kEmpty = 0;
  const int rc = sqlite3_bind_blob64(st_.handle(), i, v.empty() ? &kEmpty : v.data(), v.size(), SQLITE_TRANSIENT);
  if (rc != SQLITE_OK) st_.db().fail(rc, "bind");
  return *this;
}

Query& Query::bindNull(int i) {
  const int rc = sqlite3_bind_null(st_.handle(), i);
  if (rc != SQLITE_OK) st_.db().fail(rc, "bind");
  return *this;
}

bool Query::step() {
  const int rc = sqlite3_step(st_.handle());
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  st_.db().fail(rc, sqlite3_sql(st_.handle()));
}

void Query::run() {
  while (step()) {
  }
}

bool Query::isNull(int col) const { return sqlite3_column_type(st_.handle(), col) == SQLITE_NULL; }
std::int64_t Query::getInt(int col) const { return sqlite3_column_int64(st_.handle(), col); }
double Query::getDouble(int col) const { return sqlite3_column_double(st_.handle(), col); }

std::string Query::getText(int col) const {
  const auto* t = sqlite3_column_text(st_.handle(), col);
  return t ? std::string(reinterpret_cast<const char*>(t), static_cast<std::size_t>(sqlite3_column_bytes(st_.handle(), col)))
           : std::string();
}

std::span<const std::uint8_t> Query::getBlob(int col) const {
  const auto* b = static_cast<const std::uint8_t*>(sqlite3_column_blob(st_.handle(), col));
  const int n = sqlite3_column_bytes(st_.handle(), col);
  return b ? std::span<const std::uint8_t>(b, static_cast<std::size_t>(n)) : std::span<const std::uint8_t>();
}

Database::Database(const std::string& path, Mode mode, int busy_timeout_ms) : path_(path) {
  if (mode != Mode::kCreate && !std::filesystem::exists(path))
    throw Error(ErrorKind::kNotFound, path, "no such map file");
  int flags = SQLITE_OPEN_NOMUTEX;
  const bool read_only = mode == Mode::kReadOnly || mode == Mode::kImmutable;
  flags |= read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE;
  if (mode == Mode::kCreate) flags |= SQLITE_OPEN_CREATE;
  std::string name = path;
  if (mode == Mode::kImmutable) {
    // file: URI with the path percent-encoded (a '?', '#' or '%' in it stays part of the path).
    flags |= SQLITE_OPEN_URI;
    name = "file:";
    const std::string absolute = std::filesystem::absolute(path).string();
    for (unsigned char c : absolute) {
      if (std::isalnum(c) || c == '/' || c == '-' || c == '_' || c == '.' || c == '~') {
        name += static_cast<char>(c);
      } else {
        char hex[4];
        std::snprintf(hex, sizeof hex, "%%%02X", c);
        name += hex;
      }
    }
    name += "?immutable=1";
  }
  const int rc = sqlite3_open_v2(name.c_str(), &db_, flags, nullptr);
  if (rc != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
    sqlite3_close(db_);
    db_ = nullptr;
    throw Error(kindOf(rc), path, "cannot open: " + msg);
  }
  sqlite3_extended_result_codes(db_, 1);
  sqlite3_db_config(db_, SQLITE_DBCONFIG_DEFENSIVE, 1, nullptr);
  sqlite3_busy_timeout(db_, busy_timeout_ms);
}

Database::~Database() {
  cache_.clear();  // statements must be finalised before the connection closes
  sqlite3_close(db_);
}

void Database::exec(const std::string& sql) {
  char* err = nullptr;
  const int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    const std::string msg = err ? err : sqlite3_errstr(rc);
    sqlite3_free(err);
    throw Error(kindOf(rc), path_, msg + " (in: " + sql.substr(0, 60) + ")");
  }
}

std::int64_t Database::scalarInt(const std::string& sql) {
  Query q(*this, sql);
  return q.step() ? q.getInt(0) : 0;
}

std::string Database::scalarText(const std::string& sql) {
  Query q(*this, sql);
  return q.step() ? q.getText(0) : std::string();
}

std::int64_t Database::lastInsertRowId() const { return sqlite3_last_insert_rowid(db_); }
int Database::changes() const { return sqlite3_changes(db_); }

Statement& Database::statement(const std::string& sql) {
  auto it = cache_.find(sql);
  if (it == cache_.end()) it = cache_.emplace(sql, std::make_unique<Statement>(*this, sql)).first;
  return *it->second;
}

void Database::fail(int rc, const std::string& what) const {
  const std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
  throw Error(kindOf(rc), path_, msg + " (" + what.substr(0, 80) + ")");
}

Transaction::Transaction(Database& db, Kind kind) : db_(db) {
  db_.exec(kind == Kind::kWrite ? "BEGIN IMMEDIATE" : "BEGIN");
}

Transaction::~Transaction() {
  if (open_) {
    try {
      db_.exec("ROLLBACK");
    } catch (const Error&) {  // rollback of a failed transaction may itself fail: nothing to do
    }
  }
}

void Transaction::commit() {
  db_.exec("COMMIT");
  open_ = false;
}

}  // namespace semmap::sql
