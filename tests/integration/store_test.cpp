// The campaign store's safety: a tableless file finished, damaged, tampered and old stores
// refused with what to do; the MPI runner's batch messages read back exactly.

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cstddef>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "campaign_runs.h"
#include "wingman/mc/runner.h"

namespace wingman::mc {
namespace {

TEST(Store, AFileWithoutTablesAtTheOutputIsFinishedByTheRun) {
  // What a kill in the first milliseconds of an older wingman left: an SQLite file, no tables.
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string p = Temp("tableless.db");
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(p.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "PRAGMA journal_mode=WAL", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
  ASSERT_TRUE(Store::HoldsNothing(p));
  const RunnerSummary r = RunCampaign(c, Options(p, 2));
  EXPECT_EQ(r.executed, c.runs);
  EXPECT_EQ(static_cast<long>(Rows(p).size()), c.runs);
  EXPECT_FALSE(Store::HoldsNothing(p));
  // A store with rows is never taken for an empty one.
  EXPECT_FALSE(std::filesystem::exists(p + ".creating-" + std::to_string(::getpid())));
}

TEST(Store, ADamagedStoreIsRefusedWithHowToRecover) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string p = Temp("damaged.db");
  (void)RunCampaign(c, Options(p, 2));
  {
    // Overwrite 16 bytes of the second page's header (a b-tree page of the store).
    std::fstream f(p, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(4096);
    f.write("\x0d\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff", 16);
  }
  try {
    (void)Store::Open(p, true);
    FAIL() << "a damaged store was opened";
  } catch (const StoreError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("damaged (quick_check"), std::string::npos) << m;
    EXPECT_NE(m.find(".recover"), std::string::npos) << m;
  }
  EXPECT_THROW((void)RunCampaign(c, Options(p, 2)), StoreError);  // not "resumed"
}

void Sql(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK) << sql;
  sqlite3_close(db);
}

TEST(Store, ChangedValuesFailTheirChecksumAndNameTheRuns) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string p = Temp("tampered.db");
  (void)RunCampaign(c, Options(p, 2));
  EXPECT_EQ(Store::Open(p, true).Verify(), c.runs);
  EXPECT_EQ(Cli("verify " + p + " --replay 0.25 >/dev/null"), 0);  // 6 runs replayed, same bits
  // A payload value changed behind SQLite's back (its own check passes).
  Sql(p, "UPDATE runs SET saturation_fraction = -2.5e262 WHERE run_id = 3");
  try {
    (void)Store::Open(p, true).ReadAll();
    FAIL() << "a changed row was read";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("run 3 do not match"), std::string::npos) << e.what();
  }
  EXPECT_EQ(Cli("stats " + p + " >/dev/null 2>&1"), 2);
  EXPECT_EQ(Cli("verify " + p + " >/dev/null 2>&1"), 2);
  EXPECT_THROW((void)RunCampaign(c, Options(p, 2)), StoreError);  // no resume on top of it
  // An event's value, and the campaign record.
  const std::string q = Temp("tampered-events.db");
  (void)RunCampaign(c, Options(q, 2));
  Sql(q, "UPDATE events SET worst = worst + 1 WHERE rowid = (SELECT min(rowid) FROM events)");
  EXPECT_THROW((void)Store::Open(q, true).ReadAll(), StoreError);
  const std::string r = Temp("tampered-meta.db");
  (void)RunCampaign(c, Options(r, 2));
  Sql(r, "UPDATE meta SET value = '8' WHERE key = 'seed'");
  try {
    (void)Store::Open(r, true);
    FAIL() << "a store with a changed campaign record was opened";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("campaign record"), std::string::npos) << e.what();
  }
}

TEST(Store, AStoreOfAnOlderSchemaIsRefusedWithWhatToDo) {
  const std::string p = Temp("old.db");
  { Store s = Store::Create(p, {{"format", "wingman-campaign 1"}, {"wingman_version", "0.0.9"}}); }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(p.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(
      sqlite3_exec(db, "DELETE FROM meta WHERE key = 'schema_version'", nullptr, nullptr, nullptr),
      SQLITE_OK);
  sqlite3_close(db);
  try {
    (void)Store::Open(p, true);
    FAIL() << "an old store was opened";
  } catch (const StoreError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("wingman 0.0.9 with store schema 1"), std::string::npos) << m;
    EXPECT_NE(m.find("wingman mc CAMPAIGN --out NEW.db"), std::string::npos) << m;
  }
}

// The MPI runner's messages: a batch's records framed one after the other. They read back to
// the same bytes; every truncation reads back as the whole records before it, or is refused;
// a length past the end is refused.
TEST(Record, BatchMessagesReadBackExactlyAndRefuseDamage) {
  std::vector<RunRecord> records;
  for (int i = 0; i < 3; ++i) {
    RunResult r;
    r.metrics.pairs = {{0, 1, 10.0 + i, 0.5 * i}};
    r.metrics.min_separation = r.metrics.pairs[0];
    r.metrics.rms_formation_error_m = std::numeric_limits<double>::quiet_NaN();
    Event e;
    e.kind = EventKind::kSeparation;
    e.a = 0;
    e.b = 1;
    e.worst = 3.0 + i;
    for (int k = 0; k < i; ++k) r.metrics.events.push_back(e);
    r.steps = 10 * i;
    records.push_back(MakeRecord(40 + i, ScenarioSpec{}, r, 0.25 * i, "{\"k\": 1}"));
  }
  const std::string message = SerializeBatch(records);
  std::vector<RunRecord> back;
  ASSERT_TRUE(DeserializeBatch(message, &back));
  ASSERT_EQ(back.size(), records.size());
  std::set<std::size_t> ends = {0};
  std::size_t end = 0;
  for (std::size_t k = 0; k < records.size(); ++k) {
    EXPECT_EQ(Serialize(back[k]), Serialize(records[k])) << k;
    end += 8 + Serialize(records[k]).size();
    ends.insert(end);
  }
  ASSERT_EQ(end, message.size());
  for (std::size_t n = 0; n < message.size(); ++n) {
    const bool whole = ends.count(n) > 0;
    ASSERT_EQ(DeserializeBatch(message.substr(0, n), &back), whole) << n;
    if (whole) {
      EXPECT_EQ(back.size(), static_cast<std::size_t>(std::distance(ends.begin(), ends.find(n))));
    }
  }
  std::string long_length = message;
  long_length[7] = static_cast<char>(0x7f);  // the first record's length, far past the end
  EXPECT_FALSE(DeserializeBatch(long_length, &back));
  EXPECT_TRUE(DeserializeBatch("", &back));
  EXPECT_TRUE(back.empty());
}

}  // namespace
}  // namespace wingman::mc
