#pragma once
// Encoders for rendered frames (model section 6). PNG: libspng, JPEG: libjpeg-turbo,
// EXR: OpenEXR (half RGBA premultiplied, no background, optional float layers).
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/image.h"

namespace gridleap {

enum class ImageFormat { Png, Jpeg, Exr };
// From a name ("png", "jpeg", "jpg", "exr") or a file extension; throws UsageError.
ImageFormat parse_image_format(const std::string& name_or_path);

struct ExrExtras {
  std::map<std::string, std::vector<float>> layers;  // name -> width*height floats
  std::map<std::string, std::string> attributes;     // string attributes in the header
};

std::vector<uint8_t> encode_png(const ImageRGBA& img, const float background[3]);
std::vector<uint8_t> encode_jpeg(const ImageRGBA& img, const float background[3], int quality);
// The same from 8-bit RGB pixels (to_rgb8), width * height * 3 bytes.
std::vector<uint8_t> encode_png_rgb8(const std::vector<uint8_t>& rgb, int width, int height);
std::vector<uint8_t> encode_jpeg_rgb8(const std::vector<uint8_t>& rgb, int width, int height, int quality);
std::vector<uint8_t> encode_exr(const ImageRGBA& img, const ExrExtras& extras = {});
std::vector<uint8_t> encode_image(const ImageRGBA& img, ImageFormat f, const float background[3],
                                  int quality = 90, const ExrExtras& extras = {});

// Writes bytes to path atomically (temporary name in the same folder, fsync, rename).
void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes);

// Decoders, for tests and clients: PNG/JPEG to 8-bit RGB, EXR RGBA to float.
std::vector<uint8_t> decode_png_rgb8(const std::vector<uint8_t>& bytes, int* w, int* h);
std::vector<uint8_t> decode_jpeg_rgb8(const std::vector<uint8_t>& bytes, int* w, int* h);
ImageRGBA decode_exr_rgba(const std::vector<uint8_t>& bytes);
// Every channel other than R, G, B, A as a float layer, and every string attribute.
ExrExtras decode_exr_extras(const std::vector<uint8_t>& bytes);

}  // namespace gridleap
