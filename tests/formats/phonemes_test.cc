// Timed phonemes: TSV round trips, TextGrid reading (long, short, UTF-16), samples and bad input.
#include "formats/phonemes.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/schema.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

class PhonemesTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::TempDir("phonemes"); }
  std::string Write(const std::string& name, const std::string& content) {
    const std::string path = dir_ + "/" + name;
    std::ofstream(path, std::ios::binary) << content;
    return path;
  }
  std::string dir_;
};

const std::string kHeader = "start_ms\tend_ms\tphoneme\n";

// A long-form TextGrid with a point tier, a words tier and a phones tier (known intervals).
const std::string kLongTextGrid = R"(File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0 
xmax = 0.5 
tiers? <exists> 
size = 3 
item []: 
    item [1]:
        class = "TextTier" 
        name = "events" 
        xmin = 0 
        xmax = 0.5 
        points: size = 1 
        points [1]:
            number = 0.25 
            mark = "click" 
    item [2]:
        class = "IntervalTier" 
        name = "words" 
        xmin = 0 
        xmax = 0.5 
        intervals: size = 2 
        intervals [1]:
            xmin = 0 
            xmax = 0.1 
            text = "" 
        intervals [2]:
            xmin = 0.1 
            xmax = 0.5 
            text = "ma" 
    item [3]:
        class = "IntervalTier" 
        name = "Phones" 
        xmin = 0 
        xmax = 0.5 
        intervals: size = 4 
        intervals [1]:
            xmin = 0 
            xmax = 0.1 
            text = "" 
        intervals [2]:
            xmin = 0.1 
            xmax = 0.2505 
            text = "m" 
        intervals [3]:
            xmin = 0.2505 
            xmax = 0.4 
            text = " a"" " 
        intervals [4]:
            xmin = 0.4 
            xmax = 0.5 
            text = "   " 
)";

// The same content in Praat's short text form.
const std::string kShortTextGrid = R"(File type = "ooTextFile"
Object class = "TextGrid"

0
0.5
<exists>
3
"TextTier"
"events"
0
0.5
1
0.25
"click"
"IntervalTier"
"words"
0
0.5
2
0
0.1
""
0.1
0.5
"ma"
"IntervalTier"
"Phones"
0
0.5
4
0
0.1
""
0.1
0.2505
"m"
0.2505
0.4
" a"" "
0.4
0.5
"   "
)";

// Intervals of the "Phones" tier by construction: empty ones skipped, labels trimmed, "" unescaped.
void ExpectKnownPhones(const std::vector<TimedPhoneme>& p) {
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p[0].start_ms, 100.0);
  EXPECT_EQ(p[0].end_ms, 250.5);
  EXPECT_EQ(p[0].phoneme, "m");
  EXPECT_EQ(p[1].start_ms, 250.5);
  EXPECT_EQ(p[1].end_ms, 400.0);
  EXPECT_EQ(p[1].phoneme, "a\"");
}

TEST_F(PhonemesTest, TsvRoundTripIsExactForEveryField) {
  const std::vector<TimedPhoneme> in = {
      {0, 11, "_"}, {11, 62.25, "h"}, {62.25, 100.1, "@"}, {120, 120, "l"}, {0.1 + 200.2, 1e6 / 3, "oU"}};
  const std::string path = dir_ + "/rt.tsv";
  WritePhonemesTsv(in, path);
  const std::vector<TimedPhoneme> out = ReadPhonemes(path);
  ASSERT_EQ(out.size(), in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    EXPECT_EQ(out[i].start_ms, in[i].start_ms) << i;
    EXPECT_EQ(out[i].end_ms, in[i].end_ms) << i;
    EXPECT_EQ(out[i].phoneme, in[i].phoneme) << i;
  }
}

TEST_F(PhonemesTest, WriterWritesHeaderAndRows) {
  const std::string path = dir_ + "/w.tsv";
  WritePhonemesTsv({{11, 62, "h"}, {62, 112.5, "@"}}, path);
  EXPECT_EQ(ReadFileBytes(path), kHeader + "11\t62\th\n62\t112.5\t@\n");
}

TEST_F(PhonemesTest, ReadsTsvWithoutVersionLineAndWithCrLf) {
  const auto p = ReadPhonemes(Write("plain.tsv", "start_ms\tend_ms\tphoneme\r\n5\t7.5\tAH\r\n\r\n"));
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].start_ms, 5.0);
  EXPECT_EQ(p[0].end_ms, 7.5);
  EXPECT_EQ(p[0].phoneme, "AH");
}

TEST_F(PhonemesTest, SampleTsvHoldsTheEspeakTimings) {
  const auto p = ReadPhonemes(testing::SamplePath("phonemes/hello.tsv"));
  ASSERT_EQ(p.size(), 21u);
  EXPECT_EQ(p[0].phoneme, "h");
  EXPECT_EQ(p[0].start_ms, 11.0);
  EXPECT_EQ(p[0].end_ms, 62.0);
  EXPECT_EQ(p[3].phoneme, "oU");
  EXPECT_EQ(p[3].start_ms, 184.0);
  EXPECT_EQ(p[10].phoneme, "D");
  EXPECT_EQ(p[10].start_ms, 899.0);
  EXPECT_EQ(p[20].phoneme, "_:");
  EXPECT_EQ(p[20].start_ms, 1654.0);
  EXPECT_EQ(p[20].end_ms, 1661.0);  // the end of the audio
  for (size_t i = 1; i < p.size(); ++i) EXPECT_EQ(p[i].start_ms, p[i - 1].end_ms);
}

TEST_F(PhonemesTest, SampleTextGridEqualsSampleTsv) {
  const auto tsv = ReadPhonemes(testing::SamplePath("phonemes/hello.tsv"));
  const auto tg = ReadPhonemes(testing::SamplePath("phonemes/hello.TextGrid"));
  ASSERT_EQ(tg.size(), tsv.size());
  for (size_t i = 0; i < tsv.size(); ++i) {
    EXPECT_EQ(tg[i].start_ms, tsv[i].start_ms) << i;
    EXPECT_EQ(tg[i].end_ms, tsv[i].end_ms) << i;
    EXPECT_EQ(tg[i].phoneme, tsv[i].phoneme) << i;
  }
}

TEST_F(PhonemesTest, LongTextGridTakesThePhonesTier) {
  ExpectKnownPhones(ReadPhonemes(Write("long.TextGrid", kLongTextGrid)));
}

TEST_F(PhonemesTest, ShortTextGridTakesThePhonesTier) {
  ExpectKnownPhones(ReadPhonemes(Write("short.TextGrid", kShortTextGrid)));
  std::string marked = kShortTextGrid;
  marked.replace(marked.find("\"ooTextFile\""), 12, "\"ooTextFile short\"");
  ExpectKnownPhones(ReadPhonemes(Write("short2.TextGrid", marked)));
}

TEST_F(PhonemesTest, TextGridWithoutPhonesTierTakesTheFirstIntervalTier) {
  std::string text = kLongTextGrid;
  text.replace(text.find("\"Phones\""), 8, "\"other\"");
  const auto p = ReadPhonemes(Write("first.TextGrid", text));
  ASSERT_EQ(p.size(), 1u);  // the words tier, not the point tier before it
  EXPECT_EQ(p[0].phoneme, "ma");
  EXPECT_EQ(p[0].start_ms, 100.0);
  EXPECT_EQ(p[0].end_ms, 500.0);
}

TEST_F(PhonemesTest, ReadsUtf16TextGrid) {
  std::string text = kShortTextGrid;
  text.replace(text.find("\"m\""), 3, "\"\xc9\x99\"");  // U+0259 (schwa) in UTF-8
  // Encode as UTF-16LE with a byte order mark, as Praat does for non-ASCII text.
  std::string utf16 = "\xff\xfe";
  for (size_t i = 0; i < text.size(); ++i) {
    unsigned cp = static_cast<unsigned char>(text[i]);
    if (cp == 0xc9) cp = 0x259, ++i;
    utf16 += static_cast<char>(cp & 0xff);
    utf16 += static_cast<char>(cp >> 8);
  }
  const auto p = ReadPhonemes(Write("utf16.TextGrid", utf16));
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p[0].phoneme, "\xc9\x99");
}

TEST_F(PhonemesTest, RejectsEmptyFileDirectoryAndRandomBytes) {
  const std::string empty = Write("empty.tsv", "");
  testing::ExpectFormatError([&] { ReadPhonemes(empty); }, empty, "file", "empty");
  testing::ExpectFormatError([&] { ReadPhonemes(dir_); }, dir_, "file", "directory");
  std::string noise;
  for (int i = 0; i < 512; ++i) noise.push_back(static_cast<char>((i * 131 + 7) % 256));
  const std::string random = Write("random.tsv", noise);
  testing::ExpectFormatError([&] { ReadPhonemes(random); }, random, "content");
}

TEST_F(PhonemesTest, RejectsNewerAndMalformedVersion) {
  const std::string newer = Write("v2.tsv", "# mm-phonemes 2.0\n" + kHeader + "0\t1\ta\n");
  testing::ExpectFormatError([&] { ReadPhonemes(newer); }, newer, "version", "2.0");
  const std::string older = Write("v0.tsv", "# mm-phonemes 0.9\n" + kHeader + "0\t1\ta\n");
  testing::ExpectFormatError([&] { ReadPhonemes(older); }, older, "version", "0.9");
  const std::string other = Write("other.tsv", "# something else\n" + kHeader + "0\t1\ta\n");
  testing::ExpectFormatError([&] { ReadPhonemes(other); }, other, "line 1: version line");
  // Minor versions are compatible.
  EXPECT_EQ(ReadPhonemes(Write("v13.tsv", "# mm-phonemes 1.3\n" + kHeader + "0\t1\ta\n")).size(), 1u);
  EXPECT_EQ(ReadPhonemes(Write("v10.tsv", "# mm-phonemes 1.0\r\n" + kHeader + "0\t1\ta\n")).size(), 1u);
}

TEST_F(PhonemesTest, RejectsMissingOrReorderedColumns) {
  const std::string missing = Write("missing.tsv", "start_ms\tphoneme\n0\ta\n");
  testing::ExpectFormatError([&] { ReadPhonemes(missing); }, missing, "header", "start_ms<TAB>phoneme");
  const std::string swapped = Write("swapped.tsv", "start_ms\tphoneme\tend_ms\n0\ta\t1\n");
  testing::ExpectFormatError([&] { ReadPhonemes(swapped); }, swapped, "header");
  const std::string no_rows = Write("norows.tsv", kHeader);
  testing::ExpectFormatError([&] { ReadPhonemes(no_rows); }, no_rows, "rows", "none");
  const std::string short_row = Write("short.tsv", kHeader + "0\t1\n");
  testing::ExpectFormatError([&] { ReadPhonemes(short_row); }, short_row, "line 2", "2 in");
  const std::string long_row = Write("long.tsv", kHeader + "0\t1\ta\tb\n");
  testing::ExpectFormatError([&] { ReadPhonemes(long_row); }, long_row, "line 2", "4 in");
  const std::string gap = Write("gap.tsv", kHeader + "0\t1\ta\n\n1\t2\tb\n");
  testing::ExpectFormatError([&] { ReadPhonemes(gap); }, gap, "line 3", "empty line");
  const std::string no_label = Write("nolabel.tsv", kHeader + "0\t1\t\n");
  testing::ExpectFormatError([&] { ReadPhonemes(no_label); }, no_label, "line 2: phoneme");
}

TEST_F(PhonemesTest, RejectsBadNumbersNanAndInf) {
  for (const char* bad : {"nan", "inf", "-5", "1e3", "+1", "1.", ".5", "12ms", ""}) {
    const std::string path = Write("bad.tsv", kHeader + std::string(bad) + "\t100\ta\n");
    testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "line 2: start_ms");
  }
  const std::string end = Write("badend.tsv", kHeader + "0\tNaN\ta\n");
  testing::ExpectFormatError([&] { ReadPhonemes(end); }, end, "line 2: end_ms", "NaN");
}

TEST_F(PhonemesTest, RejectsRowsOutOfOrder) {
  const std::string backwards = Write("back.tsv", kHeader + "10\t5\ta\n");
  testing::ExpectFormatError([&] { ReadPhonemes(backwards); }, backwards, "line 2", "end_ms = 5");
  const std::string overlap = Write("overlap.tsv", kHeader + "0\t10\ta\n9\t20\tb\n");
  testing::ExpectFormatError([&] { ReadPhonemes(overlap); }, overlap, "line 3", "start_ms = 9");
  // Touching and gapped rows are in order.
  EXPECT_EQ(ReadPhonemes(Write("ok.tsv", kHeader + "0\t10\ta\n10\t20\tb\n25\t30\tc\n")).size(), 3u);
}

TEST_F(PhonemesTest, RejectsTruncatedTsvRows) {
  const std::string full = kHeader + "0\t10\tab\n10\t20\tcd\n";
  // Cut inside the second row (a cut at a line end leaves a shorter valid file: TSV has no length field).
  for (size_t cut = kHeader.size() + 8; cut < full.size() - 1; ++cut) {
    if (full[cut - 1] == '\n') continue;
    const std::string path = Write("cut.tsv", full.substr(0, cut));
    if (full.substr(0, cut).back() == 'c') {
      // "10<TAB>20<TAB>c" is a complete row with label "c": legitimately valid.
      EXPECT_EQ(ReadPhonemes(path).back().phoneme, "c");
      continue;
    }
    testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "line 3");
  }
}

TEST_F(PhonemesTest, RejectsEveryTruncationOfATextGrid) {
  const size_t last_quote = kLongTextGrid.rfind('"');
  for (size_t cut = 1; cut <= last_quote; ++cut) {
    const std::string path = Write("cut.TextGrid", kLongTextGrid.substr(0, cut));
    EXPECT_THROW(ReadPhonemes(path), FormatError) << "cut at " << cut;
  }
  for (size_t cut = 1; cut + 1 < kShortTextGrid.size(); ++cut) {
    // A cut inside the final number of the short form can still parse; cut only before the last value.
    if (cut > kShortTextGrid.rfind('"', kShortTextGrid.size() - 3)) break;
    const std::string path = Write("cut.TextGrid", kShortTextGrid.substr(0, cut));
    EXPECT_THROW(ReadPhonemes(path), FormatError) << "cut at " << cut;
  }
}

TEST_F(PhonemesTest, RejectsBadTextGrids) {
  auto with = [&](const std::string& from, const std::string& to) {
    std::string text = kLongTextGrid;
    text.replace(text.find(from), from.size(), to);
    return Write("bad.TextGrid", text);
  };
  std::string path = with("\"TextGrid\"", "\"Pitch 1\"");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "Object class", "Pitch 1");
  path = with("xmax = 0.2505", "xmax = nan");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "item [3]: intervals [2]: xmax", "nan");
  path = with("xmax = 0.2505", "xmax = --undefined--");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "xmax", "--undefined--");
  path = with("xmax = 0.2505", "xmax = 0.05");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "item [3]: intervals [2]: xmax", "0.05");
  path = with("intervals: size = 4", "intervals: size = 5");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "item [3]: intervals [5]: xmin", "end of file");
  path = with("intervals: size = 4", "intervals: size = 3");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "line 51",
                             "the number 0.4");  // the 4th interval is left over
  path = with("size = 3 \n", "size = 4 \n");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "item [4]: class", "end of file");
  path = with("\"IntervalTier\" \n        name = \"words\"", "\"FancyTier\" \n        name = \"words\"");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "item [2]: class", "FancyTier");
  path = with("        name = \"words\" \n", "");  // a missing key shifts every later value
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "item [2]: name", "number 0");
  path = with("tiers? <exists> \n", "");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "tiers?", "number 3");
  path = with("xmax = 0.2505", "xmax = 0.2505s");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "line 44", "0.2505s");
  path = with("text = \"m\"", "text = 3");
  testing::ExpectFormatError([&] { ReadPhonemes(path); }, path, "intervals [2]: text", "number 3");
  const std::string points_only = Write("points.TextGrid", R"(File type = "ooTextFile"
Object class = "TextGrid"
0
1
<exists>
1
"TextTier"
"events"
0
1
1
0.5
"x"
)");
  testing::ExpectFormatError([&] { ReadPhonemes(points_only); }, points_only, "tiers", "none of them");
  const std::string binary = Write("bin.TextGrid", std::string("ooBinaryFile\x08TextGrid", 21));
  testing::ExpectFormatError([&] { ReadPhonemes(binary); }, binary, "content");
}

TEST_F(PhonemesTest, WriterValidatesAndLeavesNoFileOnError) {
  const std::string path = dir_ + "/invalid.tsv";
  testing::ExpectFormatError([&] { WritePhonemesTsv({{10, 5, "a"}}, path); }, path, "row 1");
  testing::ExpectFormatError([&] { WritePhonemesTsv({{0, 5, "a\tb"}}, path); }, path, "row 1: phoneme");
  testing::ExpectFormatError([&] { WritePhonemesTsv({{-1, 5, "a"}}, path); }, path, "row 1: start_ms", "-1");
  testing::ExpectFormatError([&] { WritePhonemesTsv({{0, 5, "a"}, {1, 6, "b"}}, path); }, path, "row 2");
  testing::ExpectFormatError([&] { WritePhonemesTsv({}, path); }, path, "rows");
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST_F(PhonemesTest, SchemaListsTheColumnsInOrder) {
  const nlohmann::json& schema = EmbeddedSchema("phonemes");
  EXPECT_EQ(schema["format"], kPhonemesFormat);
  EXPECT_EQ(schema["version"]["major"], kPhonemesMajor);
  EXPECT_EQ(schema["version"]["minor"], kPhonemesMinor);
  ASSERT_EQ(schema["tsv"]["columns"].size(), 3u);
  EXPECT_EQ(schema["tsv"]["columns"][0]["name"], "start_ms");
  EXPECT_EQ(schema["tsv"]["columns"][1]["name"], "end_ms");
  EXPECT_EQ(schema["tsv"]["columns"][2]["name"], "phoneme");
}

TEST_F(PhonemesTest, SummaryCountsAndSpans) {
  const nlohmann::json s = SummarizePhonemes({{10, 20, "a"}, {30, 45, "b"}, {45, 50, "a"}});
  EXPECT_EQ(s["count"], 3);
  EXPECT_EQ(s["start_ms"], 10.0);
  EXPECT_EQ(s["end_ms"], 50.0);
  EXPECT_EQ(s["labelled_ms"], 30.0);
  EXPECT_EQ(s["distinct_phonemes"], (nlohmann::json{"a", "b"}));
}

}  // namespace
}  // namespace mm
