#include <gtest/gtest.h>
#include <mvmocap/error.hpp>
#include <mvmocap/recording.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

using namespace mvmocap;

namespace {

std::vector<std::uint8_t> datagram(int sensor, std::uint32_t seq) {
  Frame f;
  f.sensor_id = static_cast<std::uint16_t>(sensor);
  f.sequence = seq;
  f.timestamp_us = 1000 * seq;
  f.joints = 25;
  f.body_ids = {seq};
  for (int j = 0; j < 25; ++j) f.positions.insert(f.positions.end(), {0.01 * j, 1.0 + 0.001 * seq, 2.5});
  f.states.assign(25, 2);
  return encode_frame(f);
}

std::string temp_path(const char* name) {
  return (std::filesystem::temp_directory_path() / (std::string("mvmocap-test-") + name)).string();
}

}  // namespace

TEST(Recording, AFileCutAtAnyByteReadsBackEveryWholeRecord) {
  const std::string path = temp_path("cut.rec");
  std::remove(path.c_str());
  std::vector<std::size_t> ends;  // file size after each record
  {
    RecordingWriter w(path);
    for (std::uint32_t i = 0; i < 12; ++i) {
      const auto d = datagram(static_cast<int>(i % 3), i);
      w.append(d.data(), d.size(), 5000 + i);
    }
  }
  std::ifstream in(path, std::ios::binary);
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const RecordingContents whole = read_recording(path);
  ASSERT_EQ(whole.frames.size(), 12u);
  EXPECT_TRUE(whole.damage.empty());
  EXPECT_EQ(whole.frames[11].received_us, 5011);
  EXPECT_EQ(whole.frames[4].frame.sequence, 4u);
  const std::size_t record = (bytes.size() - 16) / 12;
  const std::string cut = temp_path("cut-part.rec");
  for (std::size_t size = 16; size < bytes.size(); size += 7) {
    {
      std::ofstream out(cut, std::ios::binary | std::ios::trunc);
      out.write(bytes.data(), static_cast<std::streamsize>(size));
    }
    const RecordingContents part = read_recording(cut);
    const std::size_t whole_records = (size - 16) / record;
    ASSERT_EQ(part.frames.size(), whole_records) << "cut at " << size;
    EXPECT_EQ(part.damage.empty(), (size - 16) % record == 0) << "cut at " << size;
    EXPECT_EQ(part.valid_bytes, 16 + whole_records * record);
  }
  // Appending to a cut recording first drops the broken tail, so the new record is readable.
  {
    std::ofstream out(cut, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(16 + 3 * record + 5));
  }
  {
    RecordingWriter w(cut);
    const auto d = datagram(2, 99);
    w.append(d.data(), d.size(), 99);
  }
  const RecordingContents repaired = read_recording(cut);
  ASSERT_EQ(repaired.frames.size(), 4u);
  EXPECT_TRUE(repaired.damage.empty());
  EXPECT_EQ(repaired.frames[3].frame.sequence, 99u);
  std::remove(cut.c_str());
  std::remove(path.c_str());
}

TEST(Recording, AppendsToAnExistingRecordingAndRefusesOtherFiles) {
  const std::string path = temp_path("append.rec");
  std::remove(path.c_str());
  for (int round = 0; round < 2; ++round) {
    RecordingWriter w(path);
    const auto d = datagram(1, round);
    w.append(d.data(), d.size(), round);
  }
  EXPECT_EQ(read_recording(path).frames.size(), 2u);
  const std::string other = temp_path("not-a-recording.txt");
  {
    std::ofstream out(other);
    out << "hello, this is not a recording";
  }
  EXPECT_THROW(RecordingWriter w(other), IoError);
  EXPECT_THROW(read_recording(other), IoError);
  EXPECT_THROW(read_recording(temp_path("does-not-exist.rec")), IoError);
  std::remove(path.c_str());
  std::remove(other.c_str());
}
