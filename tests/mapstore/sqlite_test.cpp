#include "mapstore/sqlite.hpp"

#include <gtest/gtest.h>

#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"

namespace semmap::sql {
namespace {

TEST(Sqlite, BindsStepsAndReadsEveryType) {
  Database db(":memory:", Database::Mode::kCreate);
  db.exec("CREATE TABLE t(i INTEGER, d REAL, s TEXT, b BLOB)");
  const std::vector<std::uint8_t> blob = {0, 1, 255};
  Query(db, "INSERT INTO t VALUES(?,?,?,?)").bind(1, std::int64_t(1) << 40).bind(2, 2.5).bind(3, std::string("a\0b", 3)).bindBlob(4, blob).run();
  Query q(db, "SELECT i, d, s, b FROM t");
  ASSERT_TRUE(q.step());
  EXPECT_EQ(q.getInt(0), std::int64_t(1) << 40);
  EXPECT_DOUBLE_EQ(q.getDouble(1), 2.5);
  EXPECT_EQ(q.getText(2), std::string("a\0b", 3));
  EXPECT_EQ(std::vector<std::uint8_t>(q.getBlob(3).begin(), q.getBlob(3).end()), blob);
  EXPECT_FALSE(q.step());
}

TEST(Sqlite, TransactionsRollBackUnlessCommitted) {
  Database db(":memory:", Database::Mode::kCreate);
  db.exec("CREATE TABLE t(x)");
  {
    Transaction tx(db);
    db.exec("INSERT INTO t VALUES(1)");
  }
  EXPECT_EQ(db.scalarInt("SELECT count(*) FROM t"), 0);
  {
    Transaction tx(db);
    db.exec("INSERT INTO t VALUES(1)");
    tx.commit();
  }
  EXPECT_EQ(db.scalarInt("SELECT count(*) FROM t"), 1);
}

TEST(Sqlite, ErrorsNameTheFileAndKind) {
  Database db(":memory:", Database::Mode::kCreate);
  db.exec("CREATE TABLE t(x UNIQUE)");
  db.exec("INSERT INTO t VALUES(1)");
  try {
    Query(db, "INSERT INTO t VALUES(1)").run();
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kConflict);
  }
  EXPECT_THROW(db.exec("SELECT * FROM nowhere"), Error);
  try {
    Database missing(test::tempDir("sqlite") + "/none.db", Database::Mode::kReadWrite);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kNotFound);
  }
}

TEST(Sqlite, DefensiveModeForbidsWritingTheSchemaDirectly) {
  Database db(":memory:", Database::Mode::kCreate);
  db.exec("CREATE TABLE t(x)");
  EXPECT_THROW(db.exec("PRAGMA writable_schema=ON; UPDATE sqlite_master SET sql='x'"), Error);
}

}  // namespace
}  // namespace semmap::sql
