#pragma once
namespace mvmocap {
constexpr const char* kVersion = "0.1.0";
}
