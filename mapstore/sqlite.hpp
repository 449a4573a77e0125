#pragma once
// A thin RAII layer over SQLite: connections, cached prepared statements, transactions.
// Every failure becomes semmap::Error naming the database file and SQLite's message, with
// SQLITE_CORRUPT / SQLITE_NOTADB mapped to kCorrupt, full disk / I/O to kIo, constraint
// violations to kConflict. Not thread-safe: one connection per thread at a time.
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

struct sqlite3;
struct sqlite3_stmt;

namespace semmap::sql {

class Database;

/// A prepared statement owned by its Database's cache. Use through Query.
class Statement {
 public:
  Statement(Database& db, const std::string& sql);
  ~Statement();
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  sqlite3_stmt* handle() const { return stmt_; }
  Database& db() const { return db_; }

 private:
  Database& db_;
  sqlite3_stmt* stmt_ = nullptr;
};

/// One use of a cached prepared statement: bind (1-based), step, read columns (0-based).
/// Resets the statement and clears its bindings when it goes out of scope.
class Query {
 public:
  Query(Database& db, const std::string& sql);
  ~Query();
  Query(const Query&) = delete;
  Query& operator=(const Query&) = delete;

  Query& bind(int i, std::int64_t v);
  Query& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Query& bind(int i, double v);
  Query& bind(int i, const std::string& v);
  Query& bindBlob(int i, std::span<const std::uint8_t> v);
  Query& bindNull(int i);

  /// True while a row is available.
  bool step();
  /// Steps to completion, expecting no row (INSERT / UPDATE / DELETE).
  void run();

  bool isNull(int col) const;
  std::int64_t getInt(int col) const;
  double getDouble(int col) const;
  std::string getText(int col) const;
  std::span<const std::uint8_t> getBlob(int col) const;

 private:
  Statement& st_;
};

class Database {
 public:
  /// kImmutable: read-only for a file on read-only storage (no lock, no -wal / -shm files;
  /// SQLite's `immutable` URI parameter): the file must not change while it is open.
  enum class Mode { kCreate, kReadWrite, kReadOnly, kImmutable };
  /// Opens `path`. kCreate creates a missing file. Applies SQLITE_DBCONFIG_DEFENSIVE, a busy
  /// timeout and extended error codes. Throws Error(kNotFound / kIo / kCorrupt).
  Database(const std::string& path, Mode mode, int busy_timeout_ms = 10000);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  /// Runs SQL without parameters (DDL, PRAGMA, BEGIN/COMMIT).
  void exec(const std::string& sql);
  /// A single integer / text result of a parameterless query (PRAGMA user_version ...).
  std::int64_t scalarInt(const std::string& sql);
  std::string scalarText(const std::string& sql);
  std::int64_t lastInsertRowId() const;
  int changes() const;

  Statement& statement(const std::string& sql);
  sqlite3* handle() const { return db_; }
  const std::string& path() const { return path_; }

  /// Throws the Error for SQLite result code `rc` with context `what`.
  [[noreturn]] void fail(int rc, const std::string& what) const;

 private:
  std::string path_;
  sqlite3* db_ = nullptr;
  std::map<std::string, std::unique_ptr<Statement>> cache_;
};

/// BEGIN IMMEDIATE (write) or BEGIN (read snapshot) ... COMMIT; rolls back unless committed.
class Transaction {
 public:
  enum class Kind { kWrite, kRead };
  explicit Transaction(Database& db, Kind kind = Kind::kWrite);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit();

 private:
  Database& db_;
  bool open_ = true;
};

}  // namespace semmap::sql
